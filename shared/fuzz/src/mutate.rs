//! A seeded, structure-aware mutator over valid inputs.
//!
//! Every input is one of the shipped or generated valid files with one to four mutations stacked:
//! byte-level ones (bit flips, interesting bytes, little-endian integers set to edge values — the
//! lengths and counts of the binary formats —, truncation, deletion, duplication, insertion,
//! splices with another seed) and, for text formats, token- and line-level ones (a number replaced
//! by an edge value such as 18446744073709551615, 1e30 or NaN; lines deleted, duplicated, swapped
//! or taken from another seed). Mutating valid files reaches deep into the parsers, where random
//! bytes would stop at the first check. The same seed gives the same inputs.

use rand::seq::IndexedRandom;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Numbers that break size computations, ranges and float parsing.
const EDGE_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "255",
    "65535",
    "4294967295",
    "4294967296",
    "4000000000",
    "2147483648",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "1e6",
    "1000000",
    "100000000",
    "1e30",
    "-1e30",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "5e-324",
    "0.0000001",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "1.7976931348623157e308",
    "99.9",
    "9999",
    "999999",
    "-999",
    "99999999999999999999999999",
];

/// Edge values written over 1, 2, 4 or 8 bytes (lengths, counts, ids, offsets of binary formats).
const EDGE_INTEGERS: &[u64] = &[
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    0x7fff_ffff_ffff_ffff,
    0x8000_0000_0000_0000,
    u64::MAX,
    u64::MAX - 1,
];

/// Mutates seeds into inputs; deterministic for a given seed.
pub struct Mutator {
    rng: ChaCha8Rng,
    text: bool,
}

impl Mutator {
    /// `text`: the format is text, so token- and line-level mutations apply too.
    pub fn new(seed: u64, text: bool) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), text }
    }

    /// A new input from `seeds` (at least one): a copy of one seed with 1–4 mutations, written into
    /// `out` (reused between inputs).
    pub fn next_input(&mut self, seeds: &[Vec<u8>], out: &mut Vec<u8>) {
        let seed = seeds.choose(&mut self.rng).expect("at least one seed");
        out.clear();
        out.extend_from_slice(seed);
        let count = self.rng.random_range(1..=4);
        for _ in 0..count {
            self.mutate_once(seeds, out);
        }
    }

    fn mutate_once(&mut self, seeds: &[Vec<u8>], data: &mut Vec<u8>) {
        let kinds = if self.text { 14 } else { 9 };
        match self.rng.random_range(0..kinds) {
            0 => self.flip_bit(data),
            1 => self.interesting_byte(data),
            2 => self.edge_integer(data),
            3 => self.truncate(data),
            4 => self.delete_range(data),
            5 => self.duplicate_range(data),
            6 => self.insert_random(data),
            7 => self.splice(seeds, data),
            8 => self.flip_bit(data),
            // Text formats: the token and line mutations are the ones that reach the checks.
            9..=11 => self.edge_number(data),
            12 => self.line_edit(data),
            _ => self.line_from_other(seeds, data),
        }
    }

    fn position(&mut self, len: usize) -> usize {
        if len == 0 { 0 } else { self.rng.random_range(0..len) }
    }

    fn flip_bit(&mut self, data: &mut [u8]) {
        if !data.is_empty() {
            let at = self.position(data.len());
            data[at] ^= 1 << self.rng.random_range(0..8);
        }
    }

    fn interesting_byte(&mut self, data: &mut [u8]) {
        if !data.is_empty() {
            let at = self.position(data.len());
            data[at] =
                *[0u8, 1, 0x7f, 0x80, 0xff, b'-', b'9', b'"', b'\n', b','].choose(&mut self.rng).expect("non-empty");
        }
    }

    fn edge_integer(&mut self, data: &mut [u8]) {
        let width = *[1usize, 2, 4, 8].choose(&mut self.rng).expect("non-empty");
        if data.len() < width {
            return;
        }
        let at = self.rng.random_range(0..=data.len() - width);
        let value = *EDGE_INTEGERS.choose(&mut self.rng).expect("non-empty");
        data[at..at + width].copy_from_slice(&value.to_le_bytes()[..width]);
    }

    fn truncate(&mut self, data: &mut Vec<u8>) {
        // Mostly near the end (footers, last records), sometimes anywhere.
        let len = data.len();
        let cut = if self.rng.random_bool(0.5) {
            len.saturating_sub(self.rng.random_range(1..=64))
        } else {
            self.position(len)
        };
        data.truncate(cut);
    }

    fn range(&mut self, len: usize) -> (usize, usize) {
        let start = self.position(len);
        let max = (len - start).min(256);
        let end = start + if max == 0 { 0 } else { self.rng.random_range(1..=max) };
        (start, end)
    }

    fn delete_range(&mut self, data: &mut Vec<u8>) {
        let (start, end) = self.range(data.len());
        data.drain(start..end);
    }

    fn duplicate_range(&mut self, data: &mut Vec<u8>) {
        let (start, end) = self.range(data.len());
        let copy = data[start..end].to_vec();
        let at = self.position(data.len() + 1);
        data.splice(at..at, copy);
    }

    fn insert_random(&mut self, data: &mut Vec<u8>) {
        let at = self.position(data.len() + 1);
        let mut bytes = vec![0u8; self.rng.random_range(1..=16)];
        self.rng.fill_bytes(&mut bytes);
        data.splice(at..at, bytes);
    }

    fn splice(&mut self, seeds: &[Vec<u8>], data: &mut Vec<u8>) {
        let other = seeds.choose(&mut self.rng).expect("at least one seed");
        let keep = self.position(data.len() + 1);
        let from = self.position(other.len() + 1);
        data.truncate(keep);
        data.extend_from_slice(&other[from..]);
    }

    /// Replaces one number token (digits with sign, point and exponent) by an edge value: the
    /// first token at or after a random position (wrapping), so that a whole-year weather file
    /// costs a short scan, not a list of its 300 000 numbers, per mutation.
    fn edge_number(&mut self, data: &mut Vec<u8>) {
        let from = self.position(data.len());
        let Some((start, end)) = number_token_from(data, from).or_else(|| number_token_from(data, 0)) else {
            return self.flip_bit(data);
        };
        let value = EDGE_NUMBERS.choose(&mut self.rng).expect("non-empty").as_bytes();
        data.splice(start..end, value.iter().copied());
    }

    /// The line (with its newline) holding a random byte of `data`; `None` when it is empty.
    fn random_line(&mut self, data: &[u8]) -> Option<(usize, usize)> {
        if data.is_empty() {
            return None;
        }
        let at = self.position(data.len());
        let start = data[..at].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let end = data[at..].iter().position(|&b| b == b'\n').map_or(data.len(), |i| at + i + 1);
        Some((start, end))
    }

    /// Deletes, duplicates or swaps whole lines.
    fn line_edit(&mut self, data: &mut Vec<u8>) {
        let Some((a0, a1)) = self.random_line(data) else { return };
        match self.rng.random_range(0..3) {
            0 => {
                data.drain(a0..a1);
            }
            1 => {
                let copy = data[a0..a1].to_vec();
                data.splice(a1..a1, copy);
            }
            _ => {
                let (b0, b1) = self.random_line(data).expect("non-empty");
                if b0 > a1 {
                    let (first, second) = (data[a0..a1].to_vec(), data[b0..b1].to_vec());
                    data.splice(b0..b1, first);
                    data.splice(a0..a1, second);
                }
            }
        }
    }

    /// Inserts a line of another seed (a key in the wrong section, a row in the header, …).
    fn line_from_other(&mut self, seeds: &[Vec<u8>], data: &mut Vec<u8>) {
        let other = seeds.choose(&mut self.rng).expect("at least one seed");
        let Some((s, e)) = self.random_line(other) else { return };
        let at = self.random_line(data).map_or(0, |(start, _)| start);
        data.splice(at..at, other[s..e].iter().copied());
    }
}

/// The first number token (an optional sign, digits, and an optional fraction and exponent)
/// starting at or after byte `from`, as a byte range; a position inside a number finds the next
/// one, not the number's tail.
fn number_token_from(data: &[u8], from: usize) -> Option<(usize, usize)> {
    let mut i = from;
    while i < data.len() {
        let start = i;
        if matches!(data[i], b'-' | b'+') && i + 1 < data.len() && data[i + 1].is_ascii_digit() {
            i += 1;
        }
        if data[i].is_ascii_digit()
            && (start == 0 || !(data[start - 1].is_ascii_alphanumeric() || data[start - 1] == b'.'))
        {
            while i < data.len() && (data[i].is_ascii_digit() || matches!(data[i], b'.' | b'e' | b'E' | b'_')) {
                i += 1;
            }
            return Some((start, i));
        }
        i = start + 1;
    }
    None
}

/// Every number token of `data`, in order.
#[cfg(test)]
fn number_tokens(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some((start, end)) = number_token_from(data, from) {
        out.push((start, end));
        from = end.max(start + 1);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_tokens_find_integers_floats_and_signs() {
        let text = b"days = 31\nx = -1.5e3\nname = \"a2\"\n";
        let found: Vec<&[u8]> = number_tokens(text).into_iter().map(|(s, e)| &text[s..e]).collect();
        assert_eq!(found, vec![&b"31"[..], b"-1.5e3"]);
    }

    #[test]
    fn a_number_is_found_only_from_its_start_and_lines_are_whole() {
        let text = b"a1 = 12.5\nb = -3\n";
        assert_eq!(number_token_from(text, 0), Some((5, 9)), "a1 is a name, not a number");
        assert_eq!(number_token_from(text, 6), Some((14, 16)), "from inside 12.5: the next token");
        assert_eq!(number_token_from(text, 16), None);
        let mut m = Mutator::new(1, true);
        for _ in 0..50 {
            let (start, end) = m.random_line(text).expect("non-empty");
            assert!(matches!((start, end), (0, 10) | (10, 17)), "{start}..{end}");
        }
        assert_eq!(m.random_line(b""), None);
    }

    #[test]
    fn the_same_seed_gives_the_same_inputs_and_inputs_differ() {
        let seeds = vec![b"[simulator]\ndays = 31\nstart = \"01-01\"\n".to_vec()];
        let run = |seed| {
            let mut m = Mutator::new(seed, true);
            let mut out = Vec::new();
            (0..50)
                .map(|_| {
                    m.next_input(&seeds, &mut out);
                    out.clone()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        let inputs = run(3);
        let distinct: std::collections::HashSet<_> = inputs.iter().collect();
        assert!(distinct.len() > 40, "{} distinct of 50", distinct.len());
        assert!(inputs.iter().any(|i| i != &seeds[0]));
    }
}
