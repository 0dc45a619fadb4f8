//! The embedded building model: physics that behaves, the interface contract, determinism, and
//! the calibration against EnergyPlus (the same rule-based policy on the same building).

use mb2c_building::reference::{self, Policy};
use mb2c_building::{BuildingSource, EmbeddedConfig, EmbeddedError, EmbeddedSimulator, HvacMode, LateStay};
use mb2c_building::{Period, SimError};
use mb2c_control::kpi::KpiAccumulator;
use mb2c_control::kpi::PMV_LIMIT;
use mb2c_control::reward::Reward;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{EpisodeKpis, Forecast, Layout, Observation, SetpointError, Setpoints, Stamp};
use mb2c_weather::Epw;

fn weather(city: &str) -> Epw {
    Epw::builtin(city).expect("built-in weather")
}

fn days(start_month: u32, start_day: u32, days: u32) -> Period {
    Period { start_year: 1991, start_month, start_day, days }
}

fn sim(city: &str, period: Period) -> EmbeddedSimulator {
    EmbeddedSimulator::new(EmbeddedConfig::new(weather(city), period)).expect("builds")
}

/// Steps the rule-based policy (deciding on the occupancy of the step about to start), calling
/// `each` after every step.
fn run_rule_based(sim: &mut EmbeddedSimulator, mut each: impl FnMut(&EmbeddedSimulator)) {
    let rule = RuleBased::default();
    let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::uniform(sim.info().zones.len(), 21.1, 23.3);
    while !sim.is_done() {
        sim.forecast_into(1, &mut forecast);
        rule.decide_from_forecast(&forecast, &mut setpoints).unwrap();
        sim.step(&setpoints, false).unwrap();
        each(sim);
    }
}

#[test]
fn the_energy_balance_closes_every_step() {
    for (city, period, hvac) in [
        ("chicago", days(1, 7, 3), HvacMode::Normal),
        ("fresno", days(7, 15, 3), HvacMode::Normal),
        ("chicago", days(1, 7, 2), HvacMode::Off),
    ] {
        let mut cfg = EmbeddedConfig::new(weather(city), period);
        cfg.hvac = hvac;
        let mut s = EmbeddedSimulator::new(cfg).unwrap();
        let mut worst: f64 = 0.0;
        let mut hvac_seen = 0.0;
        run_rule_based(&mut s, |s| {
            let b = s.last_energy_balance();
            worst = worst.max(b.relative_residual());
            hvac_seen += b.hvac_j.abs();
            // Every term is a real flow, of plausible size for a 463 m² building over 15 minutes.
            assert!(b.internal_j >= 0.0 && b.solar_j >= 0.0 && b.envelope_loss_j.abs() < 1e9);
        });
        // Heat in = stored + out: the brief asks for 1 %; the scheme applies every flux to both
        // sides, so it closes to rounding.
        assert!(worst < 1e-6, "{city} {hvac:?}: worst relative residual {worst:e}");
        assert_eq!(hvac_seen > 0.0, hvac == HvacMode::Normal);
    }
}

fn conditioned_temperatures(city: &str, month: u32) -> (f64, f64, f64) {
    let mut cfg = EmbeddedConfig::new(weather(city), Period::month(1991, month));
    cfg.hvac = HvacMode::Off;
    let mut s = EmbeddedSimulator::new(cfg).unwrap();
    let (mut sum, mut n, mut lo, mut hi) = (0.0, 0.0, f64::MAX, f64::MIN);
    let sp = Setpoints::uniform(5, 21.1, 23.3);
    while !s.is_done() {
        for z in &s.step(&sp, false).unwrap().zones {
            sum += z.air_temperature_c;
            n += 1.0;
            lo = lo.min(z.air_temperature_c);
            hi = hi.max(z.air_temperature_c);
        }
        // Off means off: no heating, cooling or electricity.
        let o = s.observation();
        assert!(o.hvac_electricity_kwh == 0.0 && o.zones.iter().all(|z| z.heating_kwh == 0.0 && z.cooling_kwh == 0.0));
    }
    (sum / n, lo, hi)
}

#[test]
fn with_the_hvac_off_chicago_january_floats_far_below_and_fresno_july_far_above() {
    // EnergyPlus, same building with the air loop off: zone means 17.1–20.2 °C, minimum 7.3 °C in
    // Chicago January; 30.4–33.6 °C, maximum 54 °C in Fresno July.
    let (mean, lo, _) = conditioned_temperatures("chicago", 1);
    assert!(mean < 19.5 && lo < 10.0, "Chicago January: mean {mean:.2} °C, min {lo:.1} °C");
    let (mean, _, hi) = conditioned_temperatures("fresno", 7);
    assert!(mean > 30.0 && hi > 40.0, "Fresno July: mean {mean:.2} °C, max {hi:.1} °C");
}

#[test]
fn the_south_zone_gains_more_sun_than_the_north() {
    let mut s = sim("chicago", Period::month(1991, 1));
    let mut gains = [0.0; 5];
    run_rule_based(&mut s, |s| {
        for (g, w) in gains.iter_mut().zip(s.transmitted_solar_w()) {
            *g += w * 0.25 / 1000.0;
        }
    });
    // EnergyPlus (window transmitted solar, January): SPACE1-1 692.8 kWh, SPACE3-1 218.4 kWh.
    let (south, north) = (gains[0], gains[2]);
    assert!(south > 2.5 * north, "south {south:.0} kWh, north {north:.0} kWh");
    assert!((south - 692.8).abs() < 0.05 * 692.8 && (north - 218.4).abs() < 0.05 * 218.4, "{gains:?}");
    assert_eq!(gains[4], 0.0, "the core zone has no windows");
}

#[test]
fn under_the_rule_based_policy_zones_track_the_setpoint_band_while_occupied() {
    for (city, month) in [("chicago", 1), ("fresno", 7)] {
        let mut s = sim(city, days(month, 7, 7));
        let (mut inside, mut total, mut worst) = (0u32, 0u32, 0.0f64);
        run_rule_based(&mut s, |s| {
            let o = s.observation();
            for (z, zone) in o.zones.iter().enumerate() {
                if o.environment.occupied[z] {
                    let (h, c) = (o.applied.heating_c[z], o.applied.cooling_c[z]);
                    let outside = (h - zone.air_temperature_c).max(zone.air_temperature_c - c).max(0.0);
                    total += 1;
                    inside += u32::from(outside < 0.1);
                    worst = worst.max(outside);
                }
            }
        });
        let share = f64::from(inside) / f64::from(total);
        // Only the first step of the morning recovery from the setback may fall short.
        assert!(
            share > 0.97 && worst < 2.0,
            "{city}: {share:.3} of occupied zone-steps in the band, worst {worst:.2} K outside"
        );
    }
}

fn month_kpis(city: &str, month: u32, policy: Policy) -> EpisodeKpis {
    let mut s = sim(city, Period::month(reference::YEAR, month));
    let mut kpis = KpiAccumulator::new(5, 900, Reward::PAPER, PMV_LIMIT).unwrap();
    kpis.push(s.observation()).unwrap();
    match policy {
        Policy::RuleBased => run_rule_based(&mut s, |s| kpis.push(s.observation()).unwrap()),
        Policy::ConstantOccupied => {
            let sp = Setpoints::uniform(5, 21.1, 23.3);
            while !s.is_done() {
                kpis.push(s.step(&sp, false).unwrap()).unwrap();
            }
        }
    }
    kpis.finish()
}

/// Guards the calibration reached against EnergyPlus 25.2 (see the crate README for the table and
/// the causes of the remaining differences). The tolerances are those reached, with a small margin;
/// better physics should only ever let them shrink.
#[test]
fn calibration_against_energyplus_holds() {
    let rel = |model: f64, reference: f64| (model - reference) / reference;
    for r in &reference::ENERGYPLUS_RULE_BASED {
        let city = if r.weather_file == reference::CHICAGO_WEATHER { "chicago" } else { "fresno" };
        let k = month_kpis(city, r.month, r.policy);
        let b = &k.building;
        if r.heating_kwh > 100.0 {
            // Reached: −1.9 % (Chicago), −11.7 % (Fresno, the smallest heating month).
            assert!(
                rel(b.heating_kwh, r.heating_kwh).abs() < 0.14,
                "{}: heating {:.1} vs {:.1}",
                r.name,
                b.heating_kwh,
                r.heating_kwh
            );
        } else {
            assert!(b.heating_kwh < 5.0, "{}: heating {:.1} kWh in summer", r.name, b.heating_kwh);
        }
        // Reached: +5.5 % at most.
        assert!(
            rel(b.cooling_kwh, r.cooling_kwh).abs() < 0.08,
            "{}: cooling {:.1} vs {:.1}",
            r.name,
            b.cooling_kwh,
            r.cooling_kwh
        );
        // Reached: within 5 % in winter, +15 % in summer (the DX coil's part-load power).
        assert!(
            rel(k.hvac_electricity_kwh, r.hvac_electricity_kwh).abs() < 0.18,
            "{}: electricity {:.1} vs {:.1}",
            r.name,
            k.hvac_electricity_kwh,
            r.hvac_electricity_kwh
        );
        let c = &r.comfort;
        assert_eq!(b.occupied_steps, c.occupied_zone_steps, "{}", r.name);
        // Reached: 0.08 K at most (the brief's aim: 0.5 K).
        assert!(
            (b.mean_occupied_temperature_c - c.mean_occupied_temperature_c).abs() < 0.15,
            "{}: mean occupied T {:.2} vs {:.2}",
            r.name,
            b.mean_occupied_temperature_c,
            c.mean_occupied_temperature_c
        );
        // Reached: 0.074 at most, half of which is EnergyPlus's PMV routine itself (README).
        assert!((b.pmv_mean - c.pmv_mean).abs() < 0.09, "{}: PMV mean {:.3} vs {:.3}", r.name, b.pmv_mean, c.pmv_mean);
        assert!((b.pmv_std - c.pmv_std).abs() < 0.05, "{}: PMV std {:.3} vs {:.3}", r.name, b.pmv_std, c.pmv_std);
        assert!(
            (b.violation_rate - c.violation_rate).abs() < 0.05,
            "{}: violations {:.3} vs {:.3}",
            r.name,
            b.violation_rate,
            c.violation_rate
        );
        for (per_zone, model, what) in [
            (r.cooling_kwh_per_zone, k.zones.iter().map(|z| z.cooling_kwh).collect::<Vec<_>>(), "cooling"),
            (r.heating_kwh_per_zone, k.zones.iter().map(|z| z.heating_kwh).collect::<Vec<_>>(), "heating"),
        ] {
            for (z, (m, e)) in model.iter().zip(per_zone.into_iter().flatten()).enumerate() {
                // Zones below 50 kWh a month are compared in absolute terms.
                let ok = if e >= 50.0 { rel(*m, e).abs() < 0.2 } else { (m - e).abs() < 10.0 };
                assert!(ok, "{}: {} zone {z} {m:.1} vs {e:.1}", r.name, what);
            }
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_trajectory_bit_for_bit() {
    let config = |seed| {
        let mut c = EmbeddedConfig::new(weather("chicago"), days(1, 7, 4));
        c.seed = seed;
        c.late_stay = Some(LateStay { probability: 0.5, max_hours: 2.0, occupant_fraction: 0.2 });
        c
    };
    let trajectory = |seed| {
        let mut s = EmbeddedSimulator::new(config(seed)).unwrap();
        let mut obs: Vec<Observation> = vec![s.observation().clone()];
        run_rule_based(&mut s, |s| obs.push(s.observation().clone()));
        obs
    };
    let a = trajectory(11);
    let b = trajectory(11);
    assert_eq!(a.len(), 4 * 96 + 1);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y);
        for (p, q) in x.zones.iter().zip(&y.zones) {
            assert_eq!(p.air_temperature_c.to_bits(), q.air_temperature_c.to_bits());
        }
    }
    // Another seed draws other evenings.
    let c = trajectory(12);
    assert!(a.iter().zip(&c).any(|(x, y)| x.environment.occupied != y.environment.occupied));
    // Evening stays happen after the scheduled 21:00 end.
    let late = a
        .iter()
        .filter(|o| o.environment.occupied.iter().any(|&x| x) && (o.stamp.sim_time_s % 86_400) > 21 * 3600)
        .count();
    assert!(late > 0);
}

#[test]
fn clones_and_snapshots_reproduce_the_future() {
    let mut s = sim("fresno", days(7, 10, 2));
    let sp = Setpoints::uniform(5, 21.1, 23.3);
    for _ in 0..40 {
        s.step(&sp, false).unwrap();
    }
    let mut copy = s.clone();
    let saved = s.snapshot();
    let mut ahead = Vec::new();
    for k in 0..30 {
        let sp = Setpoints::uniform(5, 19.0 + 0.1 * f64::from(k % 7), 24.5);
        ahead.push(s.step(&sp, false).unwrap().clone());
        assert_eq!(copy.step(&sp, false).unwrap(), ahead.last().unwrap());
    }
    s.restore(&saved).unwrap();
    assert_eq!(s.steps_taken(), 40);
    for (k, expected) in ahead.iter().enumerate() {
        let sp = Setpoints::uniform(5, 19.0 + 0.1 * (k % 7) as f64, 24.5);
        assert_eq!(s.step(&sp, false).unwrap(), expected);
    }
    // snapshot_into saves into an existing snapshot what snapshot would have.
    let mut into = saved.clone();
    s.snapshot_into(&mut into).unwrap();
    assert_eq!(into, s.snapshot());
    assert_ne!(into, saved);
    copy.restore(&into).unwrap();
    assert_eq!(copy.observation(), s.observation());
}

#[test]
fn invalid_setpoints_are_rejected_and_change_nothing() {
    let mut s = sim("chicago", days(1, 1, 1));
    s.step(&Setpoints::uniform(5, 20.0, 24.0), false).unwrap();
    let before = s.observation().clone();
    let mut bad_deadband = Setpoints::uniform(5, 21.0, 24.0);
    bad_deadband.heating_c[2] = 22.2;
    bad_deadband.cooling_c[2] = 22.3;
    let mut nan = Setpoints::uniform(5, 21.0, 24.0);
    nan.cooling_c[4] = f64::NAN;
    let cases = [
        (Setpoints::uniform(5, 25.0, 26.0), "heating"),
        (Setpoints::uniform(5, 20.0, 30.0), "cooling"),
        (Setpoints::uniform(4, 20.0, 24.0), "zone count"),
        (bad_deadband, "deadband"),
        (nan, "NaN"),
    ];
    for (sp, what) in cases {
        match s.step(&sp, false) {
            Err(SimError::Setpoints { step: 1, source }) => match (what, source) {
                ("heating", SetpointError::HeatingOutOfBounds { .. })
                | ("cooling", SetpointError::CoolingOutOfBounds { .. })
                | ("zone count", SetpointError::ZoneCount { expected: 5, .. })
                | ("deadband", SetpointError::Deadband { zone: 2, .. })
                | ("NaN", SetpointError::CoolingOutOfBounds { zone: 4, .. }) => {}
                (w, other) => panic!("{w}: {other}"),
            },
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(s.observation(), &before);
        assert_eq!(s.steps_taken(), 1);
    }
}

#[test]
fn episodes_have_the_requested_length_and_calendar() {
    let s = sim("chicago", Period::month(1991, 2));
    assert_eq!(s.info().episode_steps, 28 * 96);
    assert_eq!((s.info().start_month, s.info().start_day), (2, 1));
    assert_eq!(s.observation().stamp.sim_time_s, 31 * 86_400);
    // A custom period over the leap day (29 February is skipped, as with TMY weather in EnergyPlus).
    let mut s = sim("chicago", Period { start_year: 1992, start_month: 2, start_day: 28, days: 2 });
    let sp = Setpoints::uniform(5, 20.0, 24.0);
    for _ in 0..96 {
        s.step(&sp, false).unwrap();
    }
    // After 28 February comes 1 March: two calendar days after its start.
    assert_eq!(s.observation().stamp.sim_time_s, (31 + 29) * 86_400);
    while !s.is_done() {
        s.step(&sp, false).unwrap();
    }
    assert!(matches!(s.step(&sp, false), Err(SimError::EpisodeOver { steps: 192 })));
    // Several years.
    let s = sim("fresno", Period { start_year: 1991, start_month: 1, start_day: 1, days: 3 * 365 });
    assert_eq!(s.info().episode_steps, 3 * 365 * 96);
    // Bad periods are errors, not panics.
    let e = EmbeddedSimulator::new(EmbeddedConfig::new(
        weather("chicago"),
        Period { start_year: 1991, start_month: 2, start_day: 30, days: 1 },
    ));
    assert!(matches!(e, Err(EmbeddedError::Period(_))), "{e:?}");
}

#[test]
fn the_forecast_is_the_ground_truth_of_the_next_steps() {
    let mut s = sim("chicago", days(1, 30, 2));
    let mut f = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let sp = Setpoints::uniform(5, 20.0, 24.0);
    s.forecast_into(20, &mut f);
    // Step 0 reports the environment of the step about to start.
    assert_eq!(s.observation().environment, f.steps[0]);
    for _ in 0..150 {
        s.forecast_into(20, &mut f);
        assert_eq!(f.stamp, s.observation().stamp);
        let upcoming = f.steps.clone();
        s.step(&sp, false).unwrap();
        assert_eq!(s.observation().environment, upcoming[0]);
        s.forecast_into(20, &mut f);
        assert_eq!(&f.steps[..f.steps.len().min(19)], &upcoming[1..f.steps.len().min(19) + 1]);
    }
    // Shorter near the end of the episode.
    while s.steps_taken() < 190 {
        s.step(&sp, false).unwrap();
    }
    s.forecast_into(20, &mut f);
    assert_eq!(f.steps.len(), 2);
}

#[test]
fn the_observation_has_the_papers_layout_and_masks_pmv_in_empty_zones() {
    let mut s = sim("chicago", days(1, 7, 1));
    let info = s.info().clone();
    assert_eq!(info.backend, "embedded");
    assert_eq!(info.building, "5ZoneAutoDXVAV_25.2");
    assert_eq!(info.zones.iter().map(|z| z.name.as_str()).collect::<Vec<_>>(), reference::ZONES);
    assert_eq!(Layout::new(info.zones.len()).observation_dim(), 39, "the paper's 37 and the time of day");
    assert_eq!(info.zones.iter().map(|z| z.design_occupants).sum::<f64>(), 52.0);
    let mut saw_occupied = false;
    run_rule_based(&mut s, |s| {
        let o = s.observation();
        let comfort = s.comfort();
        for (z, zone) in o.zones.iter().enumerate() {
            assert!((0.0..=100.0).contains(&zone.relative_humidity_pct));
            if o.environment.occupied[z] {
                saw_occupied = true;
                assert_eq!(zone.pmv, comfort[z].pmv);
                assert!(o.occupants[z] > 0.0);
            } else {
                assert_eq!(zone.pmv, 0.0);
                assert!(comfort[z].pmv.is_finite() && comfort[z].pmv != 0.0);
            }
        }
    });
    assert!(saw_occupied);
}

#[test]
fn a_missing_building_file_is_a_clear_error() {
    let mut cfg = EmbeddedConfig::new(weather("chicago"), days(1, 1, 1));
    cfg.building = BuildingSource::Files { building: "/nonexistent/b.epJSON".into(), sizing: None };
    let e = EmbeddedSimulator::new(cfg).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/b.epJSON"), "{e}");
}

/// Issue 15: a PMV the comfort model rejects was recorded as 0.0, which reads as perfect comfort.
/// Occupants in a 40 m/s indoor gale (beyond the model's 30 m/s): the first occupied step fails,
/// naming the zone and the reason, and the observation holds NaN, not 0.
#[test]
fn a_pmv_the_comfort_model_rejects_is_an_error_not_perfect_comfort() {
    use mb2c_building::building::{BUILTIN_BUILDING, BUILTIN_BUILDING_NAME, BUILTIN_SIZING, BUILTIN_SIZING_NAME};
    let mut doc: serde_json::Value = serde_json::from_str(BUILTIN_BUILDING).unwrap();
    doc["Schedule:Compact"]["AirVelocitySch"]["data"][3]["field"] = serde_json::json!(40.0);
    let mut cfg = EmbeddedConfig::new(weather("chicago"), days(1, 8, 1));
    cfg.building = BuildingSource::Text {
        name: BUILTIN_BUILDING_NAME.into(),
        text: doc.to_string(),
        sizing: Some((BUILTIN_SIZING_NAME.into(), BUILTIN_SIZING.into())),
    };
    let mut sim = EmbeddedSimulator::new(cfg).expect("the building itself loads");
    let setpoints = Setpoints::uniform(sim.info().zones.len(), 21.1, 23.3);
    let mut steps = 0;
    let err = loop {
        match sim.step(&setpoints, false) {
            Ok(obs) => {
                for (z, occupied) in obs.zones.iter().zip(&obs.environment.occupied) {
                    assert!(!occupied || z.pmv != 0.0, "step {steps}: an occupied zone with PMV 0");
                }
                steps += 1;
                assert!(steps < 96, "no occupied step in a weekday");
            }
            Err(e) => break e,
        }
    };
    let SimError::Comfort { zone, reason, .. } = &err else { panic!("{err}") };
    assert!(zone.starts_with("SPACE") && reason.contains("air_speed_m_s = 40"), "{err}");
    assert!(sim.observation().zones.iter().any(|z| z.pmv.is_nan()), "the observation says undefined");
    assert!(err.to_string().contains("PMV is undefined"), "{err}");
}
