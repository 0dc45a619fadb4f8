//! The EnergyPlus C API, loaded at run time, and where to find the engine.
//!
//! Hand-written declarations of the functions mb2c uses (from `EnergyPlus/api/{state,runtime,
//! datatransfer,func}.h` of EnergyPlus 25.2; every one is `extern "C"`, `EnergyPlusState` is
//! `void *`, `Real64` is `double`). Binding the library at run time keeps the default build free of
//! EnergyPlus.

use std::ffi::{CStr, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::EnergyPlusError;

/// `EnergyPlusState` (opaque).
pub(crate) type State = *mut c_void;
/// A state callback: `void (*)(EnergyPlusState)`.
pub(crate) type StateCallback = extern "C" fn(State);
/// A stdout callback: `void (*)(const char *)`.
pub(crate) type MessageCallback = extern "C" fn(*const c_char);

/// `kindOfSim()` of a weather-file run period (EnergyPlus's `KindOfSim::RunPeriodWeather`).
pub(crate) const KIND_OF_SIM_RUN_PERIOD_WEATHER: c_int = 3;

/// Name of the shared library inside the engine directory.
pub const LIBRARY_FILE: &str = "libenergyplusapi.so";
/// The input data dictionary that marks an engine directory.
pub const IDD_FILE: &str = "Energy+.idd";
/// Environment variable that names the engine directory.
pub const ENGINE_DIR_VAR: &str = "MB2C_ENERGYPLUS_DIR";
/// File (inside the project venv) where `scripts/setup-energyplus.sh` writes the engine directory.
pub const ENGINE_PATH_FILE: &str = ".venv/energyplus-path";
/// The install hint every "not installed" error carries.
pub const INSTALL_HINT: &str = "run scripts/setup-energyplus.sh (it installs EnergyPlus 25.2 into .venv and records where), \
     or set MB2C_ENERGYPLUS_DIR to the directory that holds libenergyplusapi.so and Energy+.idd";

macro_rules! api {
    ($( $field:ident : fn($($arg:ty),*) $(-> $ret:ty)? = $symbol:literal; )*) => {
        /// The functions of `libenergyplusapi.so` that mb2c calls.
        pub(crate) struct Api {
            $( pub $field: unsafe extern "C" fn($($arg),*) $(-> $ret)?, )*
        }

        impl Api {
            /// Resolves every symbol of `library`.
            ///
            /// # Safety
            /// The library must be EnergyPlus's C API, whose functions have the signatures above.
            unsafe fn resolve(library: &libloading::Library, path: &Path) -> Result<Self, EnergyPlusError> {
                Ok(Self {
                    $( $field: unsafe {
                        *library
                            .get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!($symbol, "\0").as_bytes())
                            .map_err(|source| EnergyPlusError::Load {
                                path: path.to_path_buf(),
                                message: format!("symbol `{}` not found ({source}): is this EnergyPlus 25.2?", $symbol),
                            })?
                    }, )*
                })
            }
        }
    };
}

api! {
    // state.h
    state_new: fn() -> State = "stateNew";
    state_delete: fn(State) = "stateDelete";
    // runtime.h
    energyplus: fn(State, c_int, *const *const c_char) -> c_int = "energyplus";
    stop_simulation: fn(State) = "stopSimulation";
    set_console_output_state: fn(State, c_int) = "setConsoleOutputState";
    register_std_out_callback: fn(State, MessageCallback) = "registerStdOutCallback";
    callback_begin_zone_timestep_after_init_heat_balance: fn(State, StateCallback) =
        "callbackBeginZoneTimeStepAfterInitHeatBalance";
    callback_end_of_zone_timestep_after_zone_reporting: fn(State, StateCallback) =
        "callbackEndOfZoneTimeStepAfterZoneReporting";
    callback_end_of_system_timestep_after_hvac_reporting: fn(State, StateCallback) =
        "callbackEndOfSystemTimeStepAfterHVACReporting";
    // datatransfer.h
    api_data_fully_ready: fn(State) -> c_int = "apiDataFullyReady";
    api_error_flag: fn(State) -> c_int = "apiErrorFlag";
    reset_error_flag: fn(State) = "resetErrorFlag";
    request_variable: fn(State, *const c_char, *const c_char) = "requestVariable";
    get_variable_handle: fn(State, *const c_char, *const c_char) -> c_int = "getVariableHandle";
    get_variable_value: fn(State, c_int) -> f64 = "getVariableValue";
    get_meter_handle: fn(State, *const c_char) -> c_int = "getMeterHandle";
    get_meter_value: fn(State, c_int) -> f64 = "getMeterValue";
    get_actuator_handle: fn(State, *const c_char, *const c_char, *const c_char) -> c_int = "getActuatorHandle";
    set_actuator_value: fn(State, c_int, f64) = "setActuatorValue";
    month: fn(State) -> c_int = "month";
    day_of_month: fn(State) -> c_int = "dayOfMonth";
    hour: fn(State) -> c_int = "hour";
    zone_timestep_num: fn(State) -> c_int = "zoneTimeStepNum";
    num_timesteps_in_hour: fn(State) -> c_int = "numTimeStepsInHour";
    system_timestep: fn(State) -> f64 = "systemTimeStep";
    warmup_flag: fn(State) -> c_int = "warmupFlag";
    kind_of_sim: fn(State) -> c_int = "kindOfSim";
    // func.h
    energyplus_version: fn() -> *const c_char = "energyPlusVersion";
}

/// Process-wide table of loaded engines. A loaded EnergyPlus is never unloaded: it keeps global
/// state (and possibly threads) whose teardown at `dlclose` is not safe, and reloading it per
/// episode would only cost time.
static LOADED: Mutex<Vec<(PathBuf, &'static Api)>> = Mutex::new(Vec::new());

/// Loads (once per process) the engine in `dir`.
pub(crate) fn load(dir: &Path) -> Result<&'static Api, EnergyPlusError> {
    let library_path = dir.join(LIBRARY_FILE);
    let mut loaded = LOADED.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((_, api)) = loaded.iter().find(|(p, _)| *p == library_path) {
        return Ok(api);
    }
    // SAFETY: loading runs the library's initialisers; EnergyPlus's are ordinary C++ static
    // constructors. The symbols are EnergyPlus's C API with the declared signatures.
    let library = unsafe { libloading::Library::new(&library_path) }.map_err(|source| EnergyPlusError::Load {
        path: library_path.clone(),
        message: format!(
            "{source} (on Debian/Ubuntu the official build also needs the package libx11-6; {INSTALL_HINT})"
        ),
    })?;
    let api = unsafe { Api::resolve(&library, &library_path) }?;
    // Kept for the life of the process (see LOADED).
    std::mem::forget(library);
    let api: &'static Api = Box::leak(Box::new(api));
    loaded.push((library_path, api));
    Ok(api)
}

impl Api {
    /// The engine's version string, e.g. `25.2.0`.
    pub(crate) fn version(&self) -> String {
        // SAFETY: returns a pointer to a static NUL-terminated string (or null).
        let p = unsafe { (self.energyplus_version)() };
        if p.is_null() {
            return String::from("unknown");
        }
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Where an engine directory came from (for messages).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EngineSource {
    /// Given explicitly in the configuration.
    Config,
    /// The `MB2C_ENERGYPLUS_DIR` environment variable.
    EnvironmentVariable,
    /// A `.venv/energyplus-path` file written by the setup script.
    PathFile(PathBuf),
}

/// A located, checked engine directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EngineLocation {
    pub dir: PathBuf,
    pub source: EngineSource,
}

/// Finds the engine: `explicit` if given, then `MB2C_ENERGYPLUS_DIR`, then a `.venv/energyplus-path`
/// in the current directory or any parent, then the one of the repository this crate was built
/// from. A directory that is named but not an engine is an error (never silently skipped).
pub fn locate_engine(explicit: Option<&Path>) -> Result<EngineLocation, EnergyPlusError> {
    if let Some(dir) = explicit {
        return check_engine_dir(dir, EngineSource::Config, "the configured engine directory");
    }
    if let Some(value) = std::env::var_os(ENGINE_DIR_VAR).filter(|v| !v.is_empty()) {
        return check_engine_dir(Path::new(&value), EngineSource::EnvironmentVariable, ENGINE_DIR_VAR);
    }
    let mut searched = Vec::new();
    let mut candidates = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        candidates.extend(cwd.ancestors().map(|d| d.join(ENGINE_PATH_FILE)));
    }
    // The repository this crate lives in (tests and benches run from inside it).
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    candidates.push(repo.join(ENGINE_PATH_FILE));
    for file in candidates {
        if searched.contains(&file) {
            continue;
        }
        match std::fs::read_to_string(&file) {
            Ok(text) => {
                let dir = PathBuf::from(text.trim());
                let what = format!("the directory named in {}", file.display());
                return check_engine_dir(&dir, EngineSource::PathFile(file.clone()), &what);
            }
            Err(_) => searched.push(file),
        }
    }
    Err(EnergyPlusError::NotInstalled {
        searched: std::iter::once(format!("${ENGINE_DIR_VAR} (not set)"))
            .chain(searched.iter().map(|p| p.display().to_string()))
            .collect(),
    })
}

fn check_engine_dir(dir: &Path, source: EngineSource, what: &str) -> Result<EngineLocation, EnergyPlusError> {
    let missing: Vec<&str> = [LIBRARY_FILE, IDD_FILE].into_iter().filter(|f| !dir.join(f).is_file()).collect();
    if !missing.is_empty() {
        return Err(EnergyPlusError::EngineDirectory {
            dir: dir.to_path_buf(),
            what: what.to_string(),
            missing: missing.join(" and "),
        });
    }
    Ok(EngineLocation { dir: dir.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_without_the_engine_is_refused_with_the_hint() {
        let dir = std::env::temp_dir();
        let err = locate_engine(Some(&dir)).unwrap_err().to_string();
        assert!(err.contains(LIBRARY_FILE), "{err}");
        assert!(err.contains("scripts/setup-energyplus.sh"), "{err}");
    }

    #[test]
    fn not_installed_names_the_places_searched_and_the_script() {
        let err = EnergyPlusError::NotInstalled { searched: vec!["/x/.venv/energyplus-path".into()] }.to_string();
        assert!(err.contains("/x/.venv/energyplus-path") && err.contains("scripts/setup-energyplus.sh"), "{err}");
    }
}
