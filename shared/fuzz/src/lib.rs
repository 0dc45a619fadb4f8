//! Fuzz harness for every parser of outside input: scenario TOML, EPW weather, epJSON buildings,
//! MCAP recordings, model files and the bus messages the codec decodes.
//!
//! Only the stable toolchain is available (cargo-fuzz needs nightly's sanitizer flags), so this is
//! a stable, self-contained harness: a seeded structure-aware [`mutate::Mutator`] over valid seeds
//! ([`targets`]), every input run under `catch_unwind` on a worker thread the driver watches with a
//! per-input time limit, and every failing input saved. Aborts (which no `catch_unwind` stops: a
//! failed allocation, a stack overflow) are caught one level up: the driver writes each input to
//! `<crashes>/<target>/current.bin` before running it, and whoever started the process (the CI
//! test, `scripts/fuzz.sh`) reports that file when the process dies by a signal. The binary also
//! refuses single allocations above [`MAX_ALLOCATION_BYTES`], so a parser that trusts a length
//! from its input aborts there deterministically instead of maybe fitting in this machine's RAM.

pub mod mutate;
pub mod targets;

use std::io::{Seek, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Largest single allocation a parser may make on any input; larger ones abort the fuzzing
/// process, which reports the input. 8 GiB: the mcap crate (through binrw) reserves a string's
/// or byte array's u32 length from the file before reading it, up to 4 GiB of address space that
/// is never touched (the read then fails on the short input; Linux's overcommit grants the
/// reservation). That is upstream behaviour this harness found; everything of mb2c's own stays
/// far below.
pub const MAX_ALLOCATION_BYTES: usize = 8 << 30;

/// The system allocator, refusing single allocations above [`MAX_ALLOCATION_BYTES`] (the refusal
/// makes Rust abort with "memory allocation of N bytes failed").
pub struct BoundedAllocator;

unsafe impl std::alloc::GlobalAlloc for BoundedAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION_BYTES {
            return std::ptr::null_mut();
        }
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        if new_size > MAX_ALLOCATION_BYTES {
            return std::ptr::null_mut();
        }
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

/// How one campaign runs.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Inputs per target (the run stops earlier at `max_seconds`).
    pub inputs: u64,
    /// Wall-clock budget per target, if any.
    pub max_seconds: Option<f64>,
    pub seed: u64,
    /// An input running longer than this is a hang.
    pub time_limit: Duration,
    /// Failing inputs go to `<crashes>/<target>/`.
    pub crashes: PathBuf,
}

/// Outcome of one target.
#[derive(Debug, Clone, Default)]
pub struct TargetReport {
    pub target: String,
    pub inputs: u64,
    pub panics: u64,
    pub hangs: u64,
    pub seconds: f64,
    /// Slowest input (s).
    pub slowest_s: f64,
    /// Valid seeds the inputs were mutated from.
    pub seeds: usize,
    pub saved: Vec<PathBuf>,
}

impl TargetReport {
    pub fn per_second(&self) -> f64 {
        self.inputs as f64 / self.seconds.max(1e-9)
    }
}

impl std::fmt::Display for TargetReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<14} {:>7} inputs {:>8.2} s {:>9.0} inputs/s  slowest {:>7.3} s  panics {} hangs {}",
            self.target,
            self.inputs,
            self.seconds,
            self.per_second(),
            self.slowest_s,
            self.panics,
            self.hangs
        )?;
        for path in &self.saved {
            write!(f, "\n    saved {}", path.display())?;
        }
        Ok(())
    }
}

/// The message and place of the last panic on the worker thread (the default hook would print
/// every expected panic; this keeps them for the report instead).
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(non-string panic payload)".into());
        let place = info.location().map(|l| format!("{}:{}", l.file(), l.line())).unwrap_or_default();
        *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = Some(format!("{message} at {place}"));
    }));
}

fn save(dir: &Path, kind: &str, input: &[u8], why: &str) -> PathBuf {
    let path = dir.join(format!("{kind}-{:016x}.bin", mb2c_hash::fnv1a(input)));
    let _ = std::fs::write(&path, input);
    let _ = std::fs::write(path.with_extension("txt"), why);
    path
}

/// Runs one target's campaign. A hang ends the target (the stuck worker thread cannot be
/// stopped; it is left behind and the report says so).
pub fn run_target(target: &targets::Target, campaign: &Campaign) -> std::io::Result<TargetReport> {
    install_panic_hook();
    let dir = campaign.crashes.join(target.name);
    std::fs::create_dir_all(&dir)?;
    let seeds = (target.seeds)();
    let mut report = TargetReport { target: target.name.into(), ..Default::default() };
    report.seeds = seeds.len();
    let mut current = std::fs::File::create(dir.join("current.bin"))?;
    let (to_worker, inputs) = mpsc::sync_channel::<Vec<u8>>(1);
    let (to_driver, outcomes) = mpsc::channel::<(Vec<u8>, Result<(), String>)>();
    let run = target.run;
    std::thread::Builder::new().name(format!("fuzz-{}", target.name)).stack_size(64 << 20).spawn(move || {
        for input in inputs {
            let outcome = catch_unwind(AssertUnwindSafe(|| run(&input)))
                .map_err(|_| LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()).take().unwrap_or_default());
            if to_driver.send((input, outcome)).is_err() {
                break;
            }
        }
    })?;
    let mut mutator = mutate::Mutator::new(campaign.seed ^ mb2c_hash::fnv1a(target.name.as_bytes()), target.text);
    let started = Instant::now();
    let mut input = Vec::new();
    while report.inputs < campaign.inputs {
        if campaign.max_seconds.is_some_and(|s| started.elapsed().as_secs_f64() > s) {
            break;
        }
        mutator.next_input(&seeds, &mut input);
        // The input on disk before it runs: if it aborts the process, this names it.
        current.set_len(0)?;
        current.rewind()?;
        current.write_all(&input)?;
        let t0 = Instant::now();
        to_worker.send(input.clone()).expect("the worker is alive");
        match outcomes.recv_timeout(campaign.time_limit) {
            Ok((back, outcome)) => {
                input = back;
                report.slowest_s = report.slowest_s.max(t0.elapsed().as_secs_f64());
                if let Err(why) = outcome {
                    report.panics += 1;
                    report.saved.push(save(&dir, "panic", &input, &why));
                }
            }
            Err(_) => {
                report.hangs += 1;
                let why = format!("no result within {:?}", campaign.time_limit);
                report.saved.push(save(&dir, "hang", &input, &why));
                report.inputs += 1;
                break;
            }
        }
        report.inputs += 1;
    }
    report.seconds = started.elapsed().as_secs_f64();
    drop(current);
    let _ = std::fs::remove_file(dir.join("current.bin"));
    Ok(report)
}
