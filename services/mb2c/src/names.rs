//! Short, readable names for runs and their files.
//!
//! A run id is `<name>-<site>-<yyyymmdd>-<days>d-<controller>-s<seed>`, every part a slug of
//! ASCII letters, digits, `-` and `_` that starts with a letter or digit (so no part, and no id,
//! can look like a command-line option). The site is a built-in weather name as it is, or an EPW
//! file's station name from its LOCATION header (`Chicago Ohare Intl Ap` → `chicago-ohare-intl-ap`),
//! never its path. Long parts are cut and keep a hash of what was cut, so different scenarios keep
//! different ids; the id is at most [`MAX_RUN_ID`] bytes, and the files named after it (recording,
//! baseline, model) stay far below the 255 bytes a file name may have on common file systems.

use mb2c_scenario::Scenario;
use std::path::Path;

/// Longest run id, in bytes.
pub const MAX_RUN_ID: usize = 120;
/// Longest file name (one path component) on ext4, XFS, btrfs, APFS and NTFS, in bytes.
pub const MAX_FILE_NAME: usize = 255;
/// Longest scenario-name and site parts of a run id.
const MAX_NAME: usize = 48;
const MAX_SITE: usize = 32;

/// `text` as a slug of at most `max` bytes (`max` ≥ 10): ASCII letters, digits and `_` kept,
/// every other run of characters one `-`, no `-` or `_` at either end; `fallback` if nothing is
/// left. A cut slug ends in `-` and 8 hex digits of a hash of the whole text.
pub fn slug(text: &str, max: usize, fallback: &str) -> String {
    let mut out = String::with_capacity(text.len().min(max));
    for c in text.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            out.push(c);
        } else if !out.is_empty() && !out.ends_with('-') {
            out.push('-');
        }
    }
    let trimmed = out.trim_matches(|c| c == '-' || c == '_');
    if trimmed.is_empty() {
        return fallback.to_string();
    }
    if trimmed.len() <= max {
        return trimmed.to_string();
    }
    // FNV-1a: stable across builds and platforms (std's hasher is not).
    let hash = mb2c_hash::fnv1a(text.as_bytes());
    let head = trimmed[..max - 9].trim_end_matches(['-', '_']);
    format!("{head}-{:08x}", hash as u32)
}

/// The site part of a run id for `weather` (a built-in name or an EPW path; see the module docs).
/// An EPW that cannot be read falls back to its file stem, so that the run gets an id and the
/// simulator reports the file's problem.
pub fn site_label(weather: &str) -> String {
    if mb2c_weather::Epw::builtin_file(weather).is_some() {
        return slug(&weather.trim().to_ascii_lowercase(), MAX_SITE, "weather");
    }
    let station = mb2c_weather::Epw::location_of(weather).map(|l| l.city).ok().filter(|c| !c.trim().is_empty());
    let text = station.unwrap_or_else(|| {
        Path::new(weather).file_stem().map_or_else(|| weather.to_string(), |s| s.to_string_lossy().into_owned())
    });
    slug(&text.to_ascii_lowercase(), MAX_SITE, "weather")
}

/// A run id that depends only on the scenario (and the EPW's header), so that the same scenario
/// and seed give byte-identical messages (the id is inside every stamp).
pub fn run_id(scenario: &Scenario) -> String {
    let (month, day) = scenario.start_month_day();
    let id = format!(
        "{}-{}-{}{:02}{:02}-{}d-{}-s{}",
        slug(&scenario.name, MAX_NAME, "run"),
        site_label(&scenario.simulator.weather),
        scenario.simulator.year,
        month,
        day,
        scenario.simulator.days,
        scenario.controller.kind.name(),
        scenario.seed
    );
    // Only a year of many digits could pass the limit: cut with a hash, as the parts.
    slug(&id, MAX_RUN_ID, "run")
}

/// Errors if `path`'s file name is longer than a file system allows, naming it.
pub fn check_file_name(path: &Path) -> anyhow::Result<()> {
    let name = path.file_name().map_or(0, |n| n.len());
    anyhow::ensure!(
        name <= MAX_FILE_NAME,
        "{}: the file name is {name} bytes, file systems allow {MAX_FILE_NAME}",
        path.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_short_safe_and_distinct() {
        assert_eq!(slug("Chicago Ohare Intl Ap", 32, "x"), "Chicago-Ohare-Intl-Ap");
        assert_eq!(slug("--help", 32, "run"), "help");
        assert_eq!(slug("-", 32, "run"), "run");
        assert_eq!(slug("", 32, "run"), "run");
        assert_eq!(slug("  ümlaut/üé ", 32, "run"), "mlaut");
        assert_eq!(slug("a__b", 32, "run"), "a__b");
        let long_a = format!("{}-a", "x".repeat(100));
        let long_b = format!("{}-b", "x".repeat(100));
        let (a, b) = (slug(&long_a, 32, "run"), slug(&long_b, 32, "run"));
        assert!(a.len() <= 32 && b.len() <= 32, "{a} {b}");
        assert_ne!(a, b, "what was cut still tells them apart");
        assert_eq!(a, slug(&long_a, 32, "run"), "stable");
    }

    #[test]
    fn run_ids_are_readable_and_never_look_like_options() {
        let mut s = Scenario::default();
        assert_eq!(run_id(&s), "default-chicago-19910101-31d-mppi-s1");
        s.simulator.weather = "fresno".into();
        assert_eq!(run_id(&s), "default-fresno-19910101-31d-mppi-s1");
        s.simulator.weather = "chicago".into();
        for name in ["", "-", "--run-id", "-x", "   ", "/"] {
            s.name = name.into();
            let id = run_id(&s);
            assert!(id.chars().next().unwrap().is_ascii_alphanumeric(), "{name:?} → {id}");
            assert!(id.ends_with("-chicago-19910101-31d-mppi-s1"), "{name:?} → {id}");
        }
        s.name = "n".repeat(1000);
        assert!(run_id(&s).len() <= MAX_RUN_ID);
    }

    #[test]
    fn an_epw_path_gives_its_station_name() {
        let dir = std::env::temp_dir().join(format!("mb2c-names-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let epw = dir.join("USA_XX_Some.Very.Long.Station.Name.000000_TMY3.epw");
        std::fs::write(
            &epw,
            "LOCATION,Springfield Muni Ap,IL,USA,TMY3,724390,39.85,-89.68,-6.0,179.0\nDESIGN CONDITIONS\n",
        )
        .unwrap();
        assert_eq!(site_label(&epw.display().to_string()), "springfield-muni-ap");
        // Unreadable: the file stem, cut.
        let missing = dir.join(format!("{}.epw", "z".repeat(200)));
        let label = site_label(&missing.display().to_string());
        assert!(label.len() <= MAX_SITE && label.starts_with("zzz"), "{label}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn long_file_names_are_refused_by_name() {
        assert!(check_file_name(Path::new("recordings/a.mcap")).is_ok());
        let long = format!("recordings/{}.mcap", "a".repeat(300));
        let err = check_file_name(Path::new(&long)).unwrap_err().to_string();
        assert!(err.contains("305 bytes") && err.contains("255"), "{err}");
    }
}
