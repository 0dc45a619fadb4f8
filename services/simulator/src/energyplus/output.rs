//! EnergyPlus's own output files: the time-step series of `eplusout.eso` (to check the backend
//! against) and the severe/fatal messages of `eplusout.err` (to explain a failed run).

use std::path::Path;

use super::EnergyPlusError;

/// The date and time of one reported time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EsoStamp {
    pub month: u32,
    pub day: u32,
    /// The hour the step ends in, 1–24 (EnergyPlus's convention).
    pub hour: u32,
    /// Minutes past `hour - 1` at which the step ends (15, 30, 45, 60 for 4 steps per hour).
    pub end_minute: u32,
}

/// One reported series.
#[derive(Debug, Clone, PartialEq)]
pub struct EsoSeries {
    /// The key (zone, People object, `Environment`, or empty for a meter).
    pub key: String,
    /// The variable or meter name.
    pub name: String,
    pub units: String,
    pub values: Vec<f64>,
}

/// The time-step series of the last environment (the weather-file run period) of an `eplusout.eso`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Eso {
    pub environment: String,
    pub stamps: Vec<EsoStamp>,
    pub series: Vec<EsoSeries>,
}

impl Eso {
    pub fn read(path: &Path) -> Result<Self, EnergyPlusError> {
        let text = std::fs::read_to_string(path).map_err(|e| EnergyPlusError::Output {
            path: path.to_path_buf(),
            message: format!("cannot read it: {e}"),
        })?;
        Self::parse(&text).map_err(|message| EnergyPlusError::Output { path: path.to_path_buf(), message })
    }

    fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines().enumerate();
        // The data dictionary: "<id>,<fields>,<key>,<name> [<units>] !TimeStep" (meters have no key).
        let mut ids: Vec<(u32, usize)> = Vec::new();
        let mut eso = Eso::default();
        for (n, line) in lines.by_ref() {
            if line == "End of Data Dictionary" {
                break;
            }
            if n == 0 || !line.contains("!TimeStep") {
                continue;
            }
            let at = |m: &str| format!("line {}: {m}: {line}", n + 1);
            let spec = line.split(" !").next().unwrap_or(line);
            let parts: Vec<&str> = spec.splitn(3, ',').collect();
            let [id, _count, rest] = parts[..] else { return Err(at("not a dictionary entry")) };
            let id: u32 = id.parse().map_err(|_| at("bad id"))?;
            let (key, named) = match rest.split_once(',') {
                Some((k, v)) => (k.to_string(), v),
                None => (String::new(), rest),
            };
            let (name, units) = match named.rsplit_once(" [") {
                Some((name, units)) => (name.to_string(), units.trim_end_matches(']').to_string()),
                None => (named.to_string(), String::new()),
            };
            ids.push((id, eso.series.len()));
            eso.series.push(EsoSeries { key, name, units, values: Vec::new() });
        }
        ids.sort_unstable();
        for (n, line) in lines {
            if line == "End of Data" {
                break;
            }
            let at = |m: &str| format!("line {}: {m}: {line}", n + 1);
            let (id, rest) = line.split_once(',').ok_or_else(|| at("no comma"))?;
            match id {
                "1" => {
                    // A new environment: keep only the last (sizing periods come first).
                    eso.environment = rest.split(',').next().unwrap_or("").trim().to_string();
                    eso.stamps.clear();
                    for s in &mut eso.series {
                        s.values.clear();
                    }
                }
                "2" => {
                    let f: Vec<&str> = rest.split(',').map(str::trim).collect();
                    if f.len() < 7 {
                        return Err(at("short time-step stamp"));
                    }
                    let int = |s: &str| s.parse::<u32>().map_err(|_| at("bad time-step stamp"));
                    let minute = f[6].parse::<f64>().map_err(|_| at("bad end minute"))?;
                    eso.stamps.push(EsoStamp {
                        month: int(f[1])?,
                        day: int(f[2])?,
                        hour: int(f[4])?,
                        end_minute: minute.round() as u32,
                    });
                }
                _ => {
                    let id: u32 = id.parse().map_err(|_| at("bad id"))?;
                    if let Ok(i) = ids.binary_search_by_key(&id, |&(k, _)| k) {
                        let value = rest.split(',').next().unwrap_or("").trim();
                        let v = value.parse::<f64>().map_err(|_| at("bad value"))?;
                        eso.series[ids[i].1].values.push(v);
                    }
                }
            }
        }
        for s in &eso.series {
            if s.values.len() != eso.stamps.len() {
                return Err(format!(
                    "series {},{} has {} values for {} time steps",
                    s.key,
                    s.name,
                    s.values.len(),
                    eso.stamps.len()
                ));
            }
        }
        Ok(eso)
    }

    /// The values of `name` for `key` (case-insensitive, as EnergyPlus names are; empty key for meters).
    pub fn values(&self, key: &str, name: &str) -> Option<&[f64]> {
        self.series
            .iter()
            .find(|s| s.key.eq_ignore_ascii_case(key) && s.name.eq_ignore_ascii_case(name))
            .map(|s| s.values.as_slice())
    }
}

/// The severe and fatal messages of an `eplusout.err`, each with its continuation lines, at most
/// `max` lines in all (empty if the file cannot be read).
pub fn severe_and_fatal_lines(err_file: &Path, max: usize) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(err_file) else { return Vec::new() };
    let mut out = Vec::new();
    let mut in_message = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("** Severe") || t.starts_with("**  Fatal") || t.starts_with("** Fatal") {
            in_message = true;
        } else if !t.starts_with("**   ~~~   **") {
            in_message = false;
        }
        if in_message && out.len() < max {
            out.push(t.to_string());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const ESO: &str = "Program Version,EnergyPlus, Version 25.2.0-cf7368216c, YMD=2026.12.12 06:53
1,5,Environment Title[],Latitude[deg],Longitude[deg],Time Zone[],Elevation[m]
2,8,Day of Simulation[],Month[],Day of Month[],DST Indicator[1=yes 0=no],Hour[],StartMinute[],EndMinute[],DayType
7,1,Environment,Site Outdoor Air Drybulb Temperature [C] !TimeStep
585,1,SPACE1-1,Zone Air Temperature [C] !TimeStep
1047,1,SPACE1-1 PEOPLE 1,Zone Thermal Comfort Fanger Model PMV [] !TimeStep
1078,1,Electricity:HVAC [J] !TimeStep
End of Data Dictionary
1,RUNPERIOD 1,  41.98, -87.92,  -6.00, 201.00
2,1, 1, 1, 0, 1, 0.00,15.00,Tuesday
7,-4.324999999999999
585,15.875258089648934
1047,-2.225135895146524
1078,1812050.6401824795
2,1, 1, 1, 0, 1,15.00,30.00,Tuesday
7,-6.95
585,15.66
1047,-2.28
1078,2360694.5
End of Data
";

    #[test]
    fn time_step_series_are_read() {
        let eso = Eso::parse(ESO).unwrap();
        assert_eq!(eso.environment, "RUNPERIOD 1");
        assert_eq!(
            eso.stamps,
            [
                EsoStamp { month: 1, day: 1, hour: 1, end_minute: 15 },
                EsoStamp { month: 1, day: 1, hour: 1, end_minute: 30 }
            ]
        );
        assert_eq!(eso.values("space1-1", "Zone Air Temperature"), Some(&[15.875258089648934, 15.66][..]));
        assert_eq!(eso.values("SPACE1-1 People 1", "Zone Thermal Comfort Fanger Model PMV").unwrap()[1], -2.28);
        assert_eq!(eso.values("", "Electricity:HVAC").unwrap()[0], 1812050.6401824795);
        assert_eq!(eso.values("Environment", "Site Wind Speed"), None);
    }

    #[test]
    fn a_truncated_file_is_an_error_naming_the_series() {
        let cut = ESO.replace("1078,2360694.5\n", "");
        let e = Eso::parse(&cut).unwrap_err();
        assert!(e.contains("Electricity:HVAC") && e.contains("1 values for 2"), "{e}");
    }

    #[test]
    fn severe_and_fatal_messages_are_quoted_with_their_continuations() {
        let dir = std::env::temp_dir().join(format!("mb2c-err-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("eplusout.err");
        std::fs::write(
            &file,
            "Program Version,EnergyPlus\n   ** Warning ** something minor\n   **   ~~~   ** detail of the warning\n   ** Severe  ** <root>[Zone][X] - Missing required property 'volume'.\n   **   ~~~   ** more\n   **  Fatal  ** Errors occurred on processing input file.\n   ************* EnergyPlus Terminated\n",
        )
        .unwrap();
        let lines = severe_and_fatal_lines(&file, 10);
        assert_eq!(lines.len(), 3, "{lines:?}");
        assert!(lines[0].contains("Missing required property"));
        assert!(lines[1].contains("more"));
        assert!(lines[2].contains("Fatal"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
