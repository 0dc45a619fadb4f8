//! Sun position and solar irradiance on tilted surfaces.
//!
//! # Sun position
//! The declination and the equation of time come from NOAA's solar calculator algorithm (NOAA Global
//! Monitoring Laboratory, "Solar Calculation Details" spreadsheet, itself from J. Meeus, *Astronomical
//! Algorithms*, 1991). Against the published example of NREL's SPA (Reda & Andreas 2003, NREL/TP-560-34302,
//! 17 Oct 2003 12:30:30 −7 h, Golden CO) it gives the declination within 0.002° and the equation of time
//! within 0.01 min; the zenith angle then agrees within about 0.03° (SPA also applies atmospheric
//! refraction, which is deliberately left out here, as in EnergyPlus: at 40° altitude it is 0.02°).
//!
//! The sun depends on the calendar year slightly (the leap-year cycle moves a date by up to 0.75 day,
//! up to 0.3° of declination near the equinoxes). [`sun_position_in_year`] takes the year; [`sun_position`]
//! is for typical-year (TMY) weather and uses [`TYPICAL_YEAR`], a non-leap year two years after a leap
//! year, which sits in the middle of the cycle.
//!
//! Angles: altitude above the horizon; azimuth clockwise from north (east 90°, south 180°); the
//! direction vector points towards the sun in (east, north, up) coordinates.
//!
//! # Irradiance on a surface
//! Beam = DNI × cos(incidence). Sky diffuse: the Perez et al. (1990) anisotropic model (isotropic
//! part, circumsolar brightening, horizon brightening) with the coefficient table, air mass, sky
//! brightness (1353 W/m² extraterrestrial) and the near-horizontal-roof correction exactly as in
//! EnergyPlus's `SolarShading::AnisoSkyViewFactors`. Ground-reflected diffuse: isotropic,
//! GHI × albedo × (1 − cos tilt)/2. When the sun is below the horizon there is no beam and the sky
//! is treated as isotropic.

use crate::Location;

/// Year used by [`sun_position`] for typical-year weather (see the module docs).
pub const TYPICAL_YEAR: i32 = 2022;

/// cos(zenith) below which the sun counts as down (EnergyPlus `SunIsUpValue`).
pub const SUN_UP_COS_ZENITH: f64 = 1.0e-5;

/// Where the sun is, seen from a location at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SunPosition {
    /// Degrees above the horizon (negative at night).
    pub altitude_deg: f64,
    /// Degrees clockwise from north (east 90, south 180, west 270), in [0, 360).
    pub azimuth_deg: f64,
    /// cos(zenith) = sin(altitude).
    pub cos_zenith: f64,
    /// Unit vector towards the sun: (east, north, up).
    pub direction: [f64; 3],
    /// Solar declination (degrees).
    pub declination_deg: f64,
    /// Hour angle (degrees, negative in the morning, 0 at solar noon).
    pub hour_angle_deg: f64,
    /// Equation of time (minutes): apparent minus mean solar time.
    pub equation_of_time_min: f64,
}

impl SunPosition {
    pub fn is_up(&self) -> bool {
        self.cos_zenith >= SUN_UP_COS_ZENITH
    }
}

/// Julian day number of 1 January 00:00 UTC of a Gregorian `year`.
fn julian_day_of_january_first(year: i32) -> f64 {
    // Count whole days from 1 Jan 1 AD with the Gregorian leap rules; floor division keeps years ≤ 0 right.
    let y = i64::from(year) - 1;
    let days = 365 * y + y.div_euclid(4) - y.div_euclid(100) + y.div_euclid(400);
    1_721_425.5 + days as f64
}

/// Solar declination (degrees) and equation of time (minutes) at a Julian day (UTC), by NOAA's
/// algorithm (Meeus, *Astronomical Algorithms*, ch. 25 and 28, low-precision form).
pub fn declination_and_equation_of_time(julian_day_utc: f64) -> (f64, f64) {
    let t = (julian_day_utc - 2451545.0) / 36525.0;
    let mean_longitude = (280.46646 + t * (36000.76983 + t * 0.0003032)).rem_euclid(360.0);
    let mean_anomaly = 357.52911 + t * (35999.05029 - 0.0001537 * t);
    let eccentricity = 0.016708634 - t * (0.000042037 + 0.0000001267 * t);
    let m = mean_anomaly.to_radians();
    let centre = m.sin() * (1.914602 - t * (0.004817 + 0.000014 * t))
        + (2.0 * m).sin() * (0.019993 - 0.000101 * t)
        + (3.0 * m).sin() * 0.000289;
    let omega = (125.04 - 1934.136 * t).to_radians();
    let apparent_longitude = (mean_longitude + centre - 0.00569 - 0.00478 * omega.sin()).to_radians();
    let mean_obliquity = 23.0 + (26.0 + (21.448 - t * (46.815 + t * (0.00059 - t * 0.001813))) / 60.0) / 60.0;
    let obliquity = (mean_obliquity + 0.00256 * omega.cos()).to_radians();
    let declination = (obliquity.sin() * apparent_longitude.sin()).asin();
    let y = (obliquity / 2.0).tan().powi(2);
    let l0 = mean_longitude.to_radians();
    let e = eccentricity;
    let eot_rad = y * (2.0 * l0).sin() - 2.0 * e * m.sin() + 4.0 * e * y * m.sin() * (2.0 * l0).cos()
        - 0.5 * y * y * (4.0 * l0).sin()
        - 1.25 * e * e * (2.0 * m).sin();
    (declination.to_degrees(), 4.0 * eot_rad.to_degrees())
}

/// The sun for typical-year weather: `day_of_year` 1 = 1 January, `local_standard_time_h` hours
/// after local standard midnight (may exceed 24 or be negative; it simply moves the instant).
pub fn sun_position(location: &Location, day_of_year: u32, local_standard_time_h: f64) -> SunPosition {
    sun_position_in_year(location, TYPICAL_YEAR, day_of_year, local_standard_time_h)
}

/// The sun at an instant of hour `local_standard_time_h` of day `day_of_year` of calendar `year`.
pub fn sun_position_in_year(
    location: &Location,
    year: i32,
    day_of_year: u32,
    local_standard_time_h: f64,
) -> SunPosition {
    let utc_h = local_standard_time_h - location.time_zone_h;
    let jd = julian_day_of_january_first(year) + f64::from(day_of_year) - 1.0 + utc_h / 24.0;
    let (declination_deg, equation_of_time_min) = declination_and_equation_of_time(jd);
    // True solar time (minutes): clock time corrected by the equation of time and by the
    // longitude's distance from the time zone's meridian (4 min per degree).
    let true_solar_min = local_standard_time_h * 60.0 + equation_of_time_min + 4.0 * location.longitude_deg
        - 60.0 * location.time_zone_h;
    let hour_angle_deg = true_solar_min / 4.0 - 180.0;
    let (sin_lat, cos_lat) = location.latitude_deg.to_radians().sin_cos();
    let (sin_dec, cos_dec) = declination_deg.to_radians().sin_cos();
    let (sin_h, cos_h) = hour_angle_deg.to_radians().sin_cos();
    let up = sin_lat * sin_dec + cos_lat * cos_dec * cos_h;
    let east = -cos_dec * sin_h;
    let north = cos_lat * sin_dec - sin_lat * cos_dec * cos_h;
    let azimuth_deg = east.atan2(north).to_degrees().rem_euclid(360.0);
    SunPosition {
        altitude_deg: up.clamp(-1.0, 1.0).asin().to_degrees(),
        azimuth_deg,
        cos_zenith: up,
        direction: [east, north, up],
        declination_deg,
        hour_angle_deg: (hour_angle_deg + 180.0).rem_euclid(360.0) - 180.0,
        equation_of_time_min,
    }
}

/// Outward unit normal of a surface: `tilt_deg` from horizontal (0 = roof facing up, 90 = wall),
/// `azimuth_deg` the direction it faces, clockwise from north (south wall = 180).
pub fn surface_normal(tilt_deg: f64, azimuth_deg: f64) -> [f64; 3] {
    let (sin_t, cos_t) = tilt_deg.to_radians().sin_cos();
    let (sin_a, cos_a) = azimuth_deg.to_radians().sin_cos();
    [sin_t * sin_a, sin_t * cos_a, cos_t]
}

/// Cosine of the angle between the sun and a surface's outward normal (negative: the sun is
/// behind the surface). Conventions as in [`surface_normal`].
pub fn incidence_cos(sun: &SunPosition, tilt_deg: f64, azimuth_deg: f64) -> f64 {
    let n = surface_normal(tilt_deg, azimuth_deg);
    n[0] * sun.direction[0] + n[1] * sun.direction[1] + n[2] * sun.direction[2]
}

/// Irradiance on one surface (W/m²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfaceIrradiance {
    pub beam_w_m2: f64,
    pub sky_diffuse_w_m2: f64,
    pub ground_diffuse_w_m2: f64,
    /// beam + sky diffuse + ground diffuse (W/m²).
    pub total: f64,
}

/// Upper limits of the sky-clearness bins and the Perez (1990) coefficients, as EnergyPlus uses them
/// (`SolarShading.cc`; they carry more digits than the table printed in the paper).
const EPSILON_LIMITS: [f64; 7] = [1.065, 1.23, 1.5, 1.95, 2.8, 4.5, 6.2];
const F11: [f64; 8] = [-0.0083117, 0.1299457, 0.3296958, 0.5682053, 0.8730280, 1.1326077, 1.0601591, 0.6777470];
const F12: [f64; 8] = [0.5877285, 0.6825954, 0.4868735, 0.1874525, -0.3920403, -1.2367284, -1.5999137, -0.3272588];
const F13: [f64; 8] = [-0.0620636, -0.1513752, -0.2210958, -0.2951290, -0.3616149, -0.4118494, -0.3589221, -0.2504286];
const F21: [f64; 8] = [-0.0596012, -0.0189325, 0.0554140, 0.1088631, 0.2255647, 0.2877813, 0.2642124, 0.1561313];
const F22: [f64; 8] = [0.0721249, 0.0659650, -0.0639588, -0.1519229, -0.4620442, -0.8230357, -1.1272340, -1.3765031];
const F23: [f64; 8] = [-0.0220216, -0.0288748, -0.0260542, -0.0139754, 0.0012448, 0.0558651, 0.1310694, 0.2506212];
/// cos(85°): the circumsolar term's floor on cos(zenith).
const COS_85: f64 = 0.0871557;

/// The Perez sky of one instant: compute once per time step, then evaluate for every surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerezSky {
    /// Circumsolar brightening coefficient.
    pub f1: f64,
    /// Horizon brightening coefficient.
    pub f2: f64,
    /// Sky clearness ε (1 = overcast) and brightness Δ, for inspection.
    pub clearness: f64,
    pub brightness: f64,
    pub diffuse_horizontal_w_m2: f64,
    pub cos_zenith: f64,
}

impl PerezSky {
    /// `dni`, `dhi` in W/m² (negative values count as 0); `elevation_m` of the site (air mass).
    pub fn new(sun: &SunPosition, dni: f64, dhi: f64, elevation_m: f64) -> Self {
        let dni = dni.max(0.0);
        let dhi = dhi.max(0.0);
        let isotropic = Self {
            f1: 0.0,
            f2: 0.0,
            clearness: 1.0,
            brightness: 0.0,
            diffuse_horizontal_w_m2: dhi,
            cos_zenith: sun.cos_zenith,
        };
        if !sun.is_up() || dhi <= 0.0 {
            return isotropic;
        }
        let cos_z = sun.cos_zenith.min(1.0);
        let zenith = cos_z.acos();
        let zenith_deg = zenith.to_degrees();
        // Relative air mass: 1/cos Z, Kasten's form near the horizon, reduced with elevation.
        let air_mass_h = 1.0 - 0.1 * elevation_m / 1000.0;
        let air_mass = if zenith_deg <= 75.0 {
            air_mass_h / cos_z
        } else {
            air_mass_h / (cos_z + 0.15 * (93.9 - zenith_deg).powf(-1.253))
        };
        let kappa_z3 = 1.041 * zenith.powi(3);
        let clearness = ((dni + dhi) / dhi + kappa_z3) / (1.0 + kappa_z3);
        let brightness = dhi * air_mass / 1353.0;
        let bin = EPSILON_LIMITS.iter().position(|&limit| clearness < limit).unwrap_or(EPSILON_LIMITS.len());
        let f1 = (F11[bin] + F12[bin] * brightness + F13[bin] * zenith).max(0.0);
        let f2 = F21[bin] + F22[bin] * brightness + F23[bin] * zenith;
        Self { f1, f2, clearness, brightness, diffuse_horizontal_w_m2: dhi, cos_zenith: cos_z }
    }

    /// Sky diffuse irradiance (W/m²) on a surface with this `cos_incidence` of the sun and tilt.
    pub fn sky_diffuse(&self, cos_incidence: f64, tilt_deg: f64) -> f64 {
        let (sin_t, cos_t) = tilt_deg.to_radians().sin_cos();
        let isotropic = (1.0 + cos_t) / 2.0 * (1.0 - self.f1);
        let mut circumsolar_factor = cos_incidence.max(0.0) / self.cos_zenith.max(COS_85);
        // EnergyPlus: keeps a near-horizontal roof's sky diffuse close to DHI when the sun is low.
        if circumsolar_factor > 0.0 && self.cos_zenith < COS_85 && tilt_deg < 2.0 {
            circumsolar_factor = 1.0;
        }
        let multiplier = isotropic + self.f1 * circumsolar_factor + self.f2 * sin_t;
        self.diffuse_horizontal_w_m2 * multiplier.max(0.0)
    }
}

/// Beam, sky-diffuse (Perez, sea-level air mass; use [`PerezSky`] for the site elevation) and
/// ground-reflected irradiance on a surface. `dni`, `dhi`, `ghi` in W/m²; `ground_albedo` 0–1.
pub fn surface_irradiance(
    sun: &SunPosition,
    dni: f64,
    dhi: f64,
    ghi: f64,
    tilt_deg: f64,
    azimuth_deg: f64,
    ground_albedo: f64,
) -> SurfaceIrradiance {
    let sky = PerezSky::new(sun, dni, dhi, 0.0);
    surface_irradiance_with_sky(sun, &sky, dni, ghi, tilt_deg, azimuth_deg, ground_albedo)
}

/// As [`surface_irradiance`] with a precomputed sky (one per time step, shared by all surfaces).
pub fn surface_irradiance_with_sky(
    sun: &SunPosition,
    sky: &PerezSky,
    dni: f64,
    ghi: f64,
    tilt_deg: f64,
    azimuth_deg: f64,
    ground_albedo: f64,
) -> SurfaceIrradiance {
    let cos_incidence = incidence_cos(sun, tilt_deg, azimuth_deg);
    let beam_w_m2 = if sun.is_up() { dni.max(0.0) * cos_incidence.max(0.0) } else { 0.0 };
    let sky_diffuse_w_m2 = sky.sky_diffuse(cos_incidence, tilt_deg);
    let ground_diffuse_w_m2 = ghi.max(0.0) * ground_albedo * (1.0 - tilt_deg.to_radians().cos()) / 2.0;
    SurfaceIrradiance {
        beam_w_m2,
        sky_diffuse_w_m2,
        ground_diffuse_w_m2,
        total: beam_w_m2 + sky_diffuse_w_m2 + ground_diffuse_w_m2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn place(latitude_deg: f64, longitude_deg: f64, time_zone_h: f64) -> Location {
        Location {
            city: "test".into(),
            state: String::new(),
            country: String::new(),
            source: String::new(),
            wmo: String::new(),
            latitude_deg,
            longitude_deg,
            time_zone_h,
            elevation_m: 0.0,
        }
    }

    #[test]
    fn julian_day_of_known_dates() {
        // J2000.0 epoch: 2000-01-01 12:00 TT = JD 2451545.0 (Meeus, Astronomical Algorithms, ch. 7).
        assert_eq!(julian_day_of_january_first(2000) + 0.5, 2_451_545.0);
        // Meeus example 7.a: 1957 October 4.81 = JD 2436116.31; 4 Oct is day 277 of 1957.
        let jd = julian_day_of_january_first(1957) + 276.0 + 0.81;
        assert!((jd - 2_436_116.31).abs() < 1e-9);
    }

    #[test]
    fn matches_the_nrel_spa_example() {
        // Reda & Andreas (2003), NREL/TP-560-34302, Table A4/A5 example: 17 Oct 2003 12:30:30 local
        // standard time, time zone −7 h, latitude 39.742476°, longitude −105.1786°.
        // Published: geocentric declination −9.31434°, equation of time 14.641503 min,
        // topocentric zenith 50.11162° (with refraction, ≈0.017° less than geometric), azimuth 194.34024°,
        // incidence on a 30° slope facing 10° east of south (azimuth 170°): 25.18700°.
        let golden = place(39.742476, -105.1786, -7.0);
        let sun = sun_position_in_year(&golden, 2003, 290, 12.0 + 30.5 / 60.0);
        assert!((sun.declination_deg - -9.31434).abs() < 0.005, "declination {}", sun.declination_deg);
        assert!((sun.equation_of_time_min - 14.641503).abs() < 0.02, "EoT {}", sun.equation_of_time_min);
        let zenith = 90.0 - sun.altitude_deg;
        assert!((zenith - 50.11162).abs() < 0.05, "zenith {zenith}");
        assert!((sun.azimuth_deg - 194.34024).abs() < 0.05, "azimuth {}", sun.azimuth_deg);
        let incidence = incidence_cos(&sun, 30.0, 170.0).acos().to_degrees();
        assert!((incidence - 25.18700).abs() < 0.05, "incidence {incidence}");
        let d = sun.direction;
        assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn matches_noaa_solar_calculator_declinations() {
        // NOAA Solar Calculator (gml.noaa.gov/grad/solcalc) at 12:00 UTC: 2022-01-01 declination
        // −22.977999°, equation of time −3.5339856 min; 2022-07-01 (day 182) 23.08617°, −3.9086208 min.
        // The calculator's own time handling differs by a few seconds, hence 0.05 min.
        let greenwich = place(51.48, 0.0, 0.0);
        for (day, declination, eot) in [(1, -22.977999, -3.5339856), (182, 23.08617, -3.9086208)] {
            let sun = sun_position(&greenwich, day, 12.0);
            assert!((sun.declination_deg - declination).abs() < 0.002, "day {day}: {}", sun.declination_deg);
            assert!((sun.equation_of_time_min - eot).abs() < 0.05, "day {day}: {}", sun.equation_of_time_min);
        }
    }

    #[test]
    fn noon_altitude_is_ninety_minus_latitude_minus_declination() {
        // At solar noon the sun is due south (north of the tropics) at 90° − |φ − δ|.
        // June solstice 2022: 21 June (day 172), δ ≈ +23.44° (the obliquity); equinox 20 March (day 79), δ ≈ 0.
        let chicago = place(41.98, -87.92, -6.0);
        for (day, expected_declination) in [(172, 23.44), (79, 0.0), (355, -23.44)] {
            // Find solar noon: clock time when the hour angle is zero.
            let first = sun_position(&chicago, day, 12.0);
            let noon = 12.0 - first.hour_angle_deg / 15.0;
            let sun = sun_position(&chicago, day, noon);
            assert!(sun.hour_angle_deg.abs() < 1e-3);
            assert!((sun.declination_deg - expected_declination).abs() < 0.4, "day {day}: δ {}", sun.declination_deg);
            let expected_altitude = 90.0 - (41.98 - sun.declination_deg).abs();
            assert!((sun.altitude_deg - expected_altitude).abs() < 1e-6, "day {day}");
            assert!((sun.azimuth_deg - 180.0).abs() < 1e-3, "day {day}: azimuth {}", sun.azimuth_deg);
        }
    }

    #[test]
    fn morning_sun_is_in_the_east_and_night_sun_is_down() {
        let chicago = place(41.98, -87.92, -6.0);
        let morning = sun_position(&chicago, 172, 8.0);
        assert!(morning.azimuth_deg > 45.0 && morning.azimuth_deg < 135.0, "{}", morning.azimuth_deg);
        assert!(morning.direction[0] > 0.0);
        let midnight = sun_position(&chicago, 172, 0.0);
        assert!(!midnight.is_up() && midnight.altitude_deg < -20.0);
    }

    #[test]
    fn south_wall_sees_more_beam_than_north_in_winter_at_noon() {
        let chicago = place(41.98, -87.92, -6.0);
        let sun = sun_position(&chicago, 15, 12.0);
        let south = surface_irradiance(&sun, 800.0, 60.0, 300.0, 90.0, 180.0, 0.2);
        let north = surface_irradiance(&sun, 800.0, 60.0, 300.0, 90.0, 0.0, 0.2);
        assert!(south.beam_w_m2 > 600.0, "{south:?}");
        assert_eq!(north.beam_w_m2, 0.0);
        assert!(south.sky_diffuse_w_m2 > north.sky_diffuse_w_m2, "circumsolar light comes from the south");
        assert_eq!(south.ground_diffuse_w_m2, north.ground_diffuse_w_m2);
        assert!((south.ground_diffuse_w_m2 - 300.0 * 0.2 * 0.5).abs() < 1e-9);
        assert!((south.total - (south.beam_w_m2 + south.sky_diffuse_w_m2 + south.ground_diffuse_w_m2)).abs() < 1e-12);
    }

    #[test]
    fn horizontal_surface_receives_dhi_and_beam_times_cos_zenith() {
        // Consistency of the Perez model: on a horizontal surface the sky diffuse is the DHI itself.
        let fresno = place(36.78, -119.72, -8.0);
        for (day, hour, dni, dhi) in [(172, 12.0, 850.0, 90.0), (15, 9.0, 300.0, 150.0), (100, 16.5, 50.0, 200.0)] {
            let sun = sun_position(&fresno, day, hour);
            let flat = surface_irradiance(&sun, dni, dhi, dni * sun.cos_zenith + dhi, 0.0, 180.0, 0.2);
            assert!((flat.sky_diffuse_w_m2 - dhi).abs() < 1e-9, "{flat:?}");
            assert!((flat.beam_w_m2 - dni * sun.cos_zenith).abs() < 1e-9);
            assert_eq!(flat.ground_diffuse_w_m2, 0.0);
        }
    }

    #[test]
    fn perez_coefficients_by_hand() {
        // A hand evaluation of the EnergyPlus formulas: zenith 60° (cos 0.5), DNI 600, DHI 100, sea level.
        // Air mass 1/0.5 = 2; Δ = 100·2/1353 = 0.147820; Z = π/3 = 1.047198 rad, κZ³ = 1.041·1.148381 = 1.195464;
        // ε = (700/100 + 1.195464)/(2.195464) = 3.732907 → bin 6 (2.8 ≤ ε < 4.5, index 5).
        // F1 = 1.1326077 − 1.2367284·0.147820 − 0.4118494·1.047198 = 0.518507 (> 0)
        // F2 = 0.2877813 − 0.8230357·0.147820 + 0.0558651·1.047198 = 0.224622
        let sun = SunPosition {
            altitude_deg: 30.0,
            azimuth_deg: 180.0,
            cos_zenith: 0.5,
            direction: [0.0, -(0.75f64).sqrt(), 0.5],
            declination_deg: 0.0,
            hour_angle_deg: 0.0,
            equation_of_time_min: 0.0,
        };
        let sky = PerezSky::new(&sun, 600.0, 100.0, 0.0);
        assert!((sky.brightness - 0.147820).abs() < 1e-6);
        assert!((sky.clearness - 3.732907).abs() < 1e-5, "{}", sky.clearness);
        assert!((sky.f1 - 0.518507).abs() < 1e-5, "{}", sky.f1);
        assert!((sky.f2 - 0.224622).abs() < 1e-5, "{}", sky.f2);
        // South wall facing the sun: cos θ = cos(30°) = 0.866025; multiplier = 0.5(1−F1) + F1·0.866025/0.5 + F2.
        let wall = sky.sky_diffuse(incidence_cos(&sun, 90.0, 180.0), 90.0);
        let expected = 100.0 * (0.5 * (1.0 - 0.518507) + 0.518507 * 0.866025 / 0.5 + 0.224622);
        assert!((wall - expected).abs() < 1e-3, "{wall} vs {expected}");
    }

    #[test]
    fn no_beam_and_isotropic_sky_when_the_sun_is_down() {
        let chicago = place(41.98, -87.92, -6.0);
        let night = sun_position(&chicago, 15, 2.0);
        let r = surface_irradiance(&night, 100.0, 10.0, 10.0, 90.0, 180.0, 0.2);
        assert_eq!(r.beam_w_m2, 0.0);
        assert!((r.sky_diffuse_w_m2 - 5.0).abs() < 1e-12);
    }
}
