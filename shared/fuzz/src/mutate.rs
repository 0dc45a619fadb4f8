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
            9 | 10 | 11 => self.edge_number(data),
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

    /// Replaces one number token (digits with sign, point and exponent) by an edge value.
    fn edge_number(&mut self, data: &mut Vec<u8>) {
        let numbers: Vec<(usize, usize)> = number_tokens(data);
        let Some(&(start, end)) = numbers.choose(&mut self.rng) else {
            return self.flip_bit(data);
        };
        let value = EDGE_NUMBERS.choose(&mut self.rng).expect("non-empty").as_bytes().to_vec();
        data.splice(start..end, value);
    }

    fn lines(data: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut start = 0;
        for (i, &b) in data.iter().enumerate() {
            if b == b'\n' {
                out.push((start, i + 1));
                start = i + 1;
            }
        }
        if start < data.len() {
            out.push((start, data.len()));
        }
        out
    }

    /// Deletes, duplicates or swaps whole lines.
    fn line_edit(&mut self, data: &mut Vec<u8>) {
        let lines = Self::lines(data);
        if lines.is_empty() {
            return;
        }
        let (a0, a1) = lines[self.position(lines.len())];
        match self.rng.random_range(0..3) {
            0 => {
                data.drain(a0..a1);
            }
            1 => {
                let copy = data[a0..a1].to_vec();
                data.splice(a1..a1, copy);
            }
            _ => {
                let (b0, b1) = lines[self.position(lines.len())];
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
        let lines = Self::lines(other);
        if lines.is_empty() {
            return;
        }
        let (s, e) = lines[self.position(lines.len())];
        let at_lines = Self::lines(data);
        let at = if at_lines.is_empty() { 0 } else { at_lines[self.position(at_lines.len())].0 };
        data.splice(at..at, other[s..e].to_vec());
    }
}

/// Byte ranges of number tokens in text: an optional sign, digits, and an optional fraction and
/// exponent.
fn number_tokens(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < data.len() {
        let start = i;
        if matches!(data[i], b'-' | b'+') && i + 1 < data.len() && data[i + 1].is_ascii_digit() {
            i += 1;
        }
        if data[i].is_ascii_digit() && (start == 0 || !data[start - 1].is_ascii_alphanumeric()) {
            while i < data.len() && (data[i].is_ascii_digit() || matches!(data[i], b'.' | b'e' | b'E' | b'_')) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i = start + 1;
        }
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
