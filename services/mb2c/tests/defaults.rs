//! The defaults of `[reward]` and `[baseline]` reproduce the KPIs and rewards of the code before
//! those sections existed, bit for bit. The expected values were printed (`{:?}` of the
//! `EpisodeKpis`, which writes every f64 in its shortest exact form) by commit e14d61f, the last
//! without them, from the same in-process runs: the rule-based policy over three days (Chicago
//! January, Fresno July) and the three sampling planners over one day of ground-truth rollouts
//! (small K and H, which only makes them fast). Each case runs twice: from the default scenario,
//! and from its TOML with every default written out. MPPI runs at the paper's settings (one
//! iteration, λ and σ fixed), which the converged default of 2026-12-24 leaves bit for bit as
//! they were.

use mb2c_scenario::{ControllerKind, RolloutSource, Scenario};

fn cases() -> Vec<(&'static str, Scenario)> {
    let mut out = Vec::new();
    let mut rb = Scenario::default();
    rb.controller.kind = ControllerKind::RuleBased;
    rb.simulator.days = 3;
    out.push(("rule-based chicago 01-01 3 days", rb.clone()));
    let mut rbf = rb.clone();
    rbf.simulator.weather = "fresno".into();
    rbf.simulator.start = "07-01".into();
    out.push(("rule-based fresno 07-01 3 days", rbf));
    for kind in [ControllerKind::Mppi, ControllerKind::RandomShooting, ControllerKind::Cem] {
        let mut g = Scenario::default();
        g.controller.kind = kind;
        g.controller.rollouts = RolloutSource::GroundTruth;
        g.controller.samples = 40;
        g.controller.horizon = 6;
        g.controller.cem.elites = 8;
        g.controller.cem.iterations = 2;
        g.simulator.days = 1;
        g.simulator.start = "01-02".into();
        if kind == ControllerKind::Mppi {
            g.controller.mppi.iterations = 1;
            g.controller.mppi.target_ess = 0.0;
            g.controller.mppi.adapted_sigma_floor_c = 0.0;
        }
        out.push((kind.name(), g));
    }
    out
}

const GOLDEN: &[(&str, &str)] = &[
    (
        "rule-based chicago 01-01 3 days",
        "EpisodeKpis { steps: 288, zones: [ZoneKpis { heating_kwh: 52.74796011831783, cooling_kwh: 21.85545598111155, occupied_steps: 156, pmv_mean: -0.27748412051481536, pmv_std: 0.3047579563336664, violation_rate: 0.14743589743589744, pmv_hours: 0.45265696541081724, discomfort_degree_hours: 0.008228675807391284, mean_occupied_temperature_c: 22.44937364188253 }, ZoneKpis { heating_kwh: 19.897706902821373, cooling_kwh: 17.718876474392665, occupied_steps: 156, pmv_mean: -0.2206622451014184, pmv_std: 0.3251273333912816, violation_rate: 0.10897435897435898, pmv_hours: 0.30548406045780974, discomfort_degree_hours: 0.010615961394952578, mean_occupied_temperature_c: 22.50306698673801 }, ZoneKpis { heating_kwh: 50.0791254146466, cooling_kwh: 15.074706971558536, occupied_steps: 156, pmv_mean: -0.29045652457117344, pmv_std: 0.27918436859714746, violation_rate: 0.1346153846153846, pmv_hours: 0.3984152227448966, discomfort_degree_hours: 0.011727644359885048, mean_occupied_temperature_c: 22.436928411840825 }, ZoneKpis { heating_kwh: 20.94746473363508, cooling_kwh: 10.106524394900257, occupied_steps: 156, pmv_mean: -0.33316072949970343, pmv_std: 0.2633553325010223, violation_rate: 0.1282051282051282, pmv_hours: 0.3837320180049905, discomfort_degree_hours: 0.05016980814741512, mean_occupied_temperature_c: 22.204171090491336 }, ZoneKpis { heating_kwh: 5.6243958579206605, cooling_kwh: 76.32108851484622, occupied_steps: 156, pmv_mean: -0.09898613817519394, pmv_std: 0.22890593519176486, violation_rate: 0.01282051282051282, pmv_hours: 0.02504351679419195, discomfort_degree_hours: 0.13668352893749613, mean_occupied_temperature_c: 22.855545349991537 }], building: ZoneKpis { heating_kwh: 149.29665302734165, cooling_kwh: 141.07665233680922, occupied_steps: 780, pmv_mean: -0.24414995157246092, pmv_std: 0.2936275375515751, violation_rate: 0.1064102564102564, pmv_hours: 1.5653317834127067, discomfort_degree_hours: 0.21742561864714016, mean_occupied_temperature_c: 22.489817096188688 }, hvac_electricity_kwh: 300.6917909771643, reward: -423.53810863995494, fallback_steps: 0 }",
    ),
    (
        "rule-based fresno 07-01 3 days",
        "EpisodeKpis { steps: 288, zones: [ZoneKpis { heating_kwh: 0.0, cooling_kwh: 142.51095753899202, occupied_steps: 156, pmv_mean: -0.41718227402604763, pmv_std: 0.14901974669697893, violation_rate: 0.07692307692307693, pmv_hours: 0.1259365786972377, discomfort_degree_hours: 1.865174681370263e-14, mean_occupied_temperature_c: 23.30000000000006 }, ZoneKpis { heating_kwh: 0.0, cooling_kwh: 94.7009895006799, occupied_steps: 156, pmv_mean: -0.26150476050552796, pmv_std: 0.3004733885893526, violation_rate: 0.07051282051282051, pmv_hours: 0.15472835428213408, discomfort_degree_hours: 1.4210854715202004e-14, mean_occupied_temperature_c: 23.2963150443348 }, ZoneKpis { heating_kwh: 0.0, cooling_kwh: 166.36271874337945, occupied_steps: 156, pmv_mean: -0.361131627223644, pmv_std: 0.15868087800693345, violation_rate: 0.07051282051282051, pmv_hours: 0.09560022280515815, discomfort_degree_hours: 0.23569049864757297, mean_occupied_temperature_c: 23.306043346119207 }, ZoneKpis { heating_kwh: 0.0, cooling_kwh: 100.32953574297595, occupied_steps: 156, pmv_mean: -0.18100327351669615, pmv_std: 0.3678812707178691, violation_rate: 0.057692307692307696, pmv_hours: 0.09899947850680058, discomfort_degree_hours: 0.007069128752275056, mean_occupied_temperature_c: 23.29642907398695 }, ZoneKpis { heating_kwh: 0.0, cooling_kwh: 150.57244777033384, occupied_steps: 156, pmv_mean: -0.602518474855557, pmv_std: 0.1203722910907765, violation_rate: 0.1794871794871795, pmv_hours: 0.8712134270684416, discomfort_degree_hours: 5.5067062021407764e-14, mean_occupied_temperature_c: 23.256570009675272 }], building: ZoneKpis { heating_kwh: 0.0, cooling_kwh: 654.4766492963611, occupied_steps: 780, pmv_mean: -0.36466808202549483, pmv_std: 0.27971963464996336, violation_rate: 0.09102564102564102, pmv_hours: 1.3464780613597724, discomfort_degree_hours: 0.24275962739993595, mean_occupied_temperature_c: 23.2910714948229 }, hvac_electricity_kwh: 309.33696555084686, reward: -733.9288969823995, fallback_steps: 0 }",
    ),
    (
        "mppi",
        "EpisodeKpis { steps: 96, zones: [ZoneKpis { heating_kwh: 16.228803625383282, cooling_kwh: 4.351551244131525, occupied_steps: 52, pmv_mean: -0.22166765194168858, pmv_std: 0.2592900281278407, violation_rate: 0.038461538461538464, pmv_hours: 0.013703707424431832, discomfort_degree_hours: 8.881784197001252e-16, mean_occupied_temperature_c: 23.072947404727238 }, ZoneKpis { heating_kwh: 7.460061154914023, cooling_kwh: 3.221570002889213, occupied_steps: 52, pmv_mean: -0.20164216261173087, pmv_std: 0.24862880977871837, violation_rate: 0.0, pmv_hours: 0.0, discomfort_degree_hours: 1.7763568394002505e-15, mean_occupied_temperature_c: 23.071456899093484 }, ZoneKpis { heating_kwh: 15.299579288625164, cooling_kwh: 4.973570574772099, occupied_steps: 52, pmv_mean: -0.2017490343036935, pmv_std: 0.2531246245847417, violation_rate: 0.019230769230769232, pmv_hours: 0.018192002991606282, discomfort_degree_hours: 8.881784197001252e-16, mean_occupied_temperature_c: 23.129451380892018 }, ZoneKpis { heating_kwh: 7.1084050752625565, cooling_kwh: 3.400973595347128, occupied_steps: 52, pmv_mean: -0.25934307306612964, pmv_std: 0.2154696002288567, violation_rate: 0.0, pmv_hours: 0.0, discomfort_degree_hours: 1.7763568394002505e-15, mean_occupied_temperature_c: 22.839111656576982 }, ZoneKpis { heating_kwh: 2.4359768915416304, cooling_kwh: 25.44404378216765, occupied_steps: 52, pmv_mean: -0.0801721296432523, pmv_std: 0.21812193007566869, violation_rate: 0.0, pmv_hours: 0.0, discomfort_degree_hours: 0.014081547014946239, mean_occupied_temperature_c: 23.21405340483595 }], building: ZoneKpis { heating_kwh: 48.53282603572663, cooling_kwh: 41.39170919930763, occupied_steps: 260, pmv_mean: -0.19291481031329902, pmv_std: 0.24707430726111157, violation_rate: 0.011538461538461539, pmv_hours: 0.031895710416038114, discomfort_degree_hours: 0.014081547014951568, mean_occupied_temperature_c: 23.065404149225113 }, hvac_electricity_kwh: 87.57020887527366, reward: -121.3426789182999, fallback_steps: 0 }",
    ),
    (
        "random-shooting",
        "EpisodeKpis { steps: 96, zones: [ZoneKpis { heating_kwh: 19.787893852008715, cooling_kwh: 5.293597581639163, occupied_steps: 52, pmv_mean: -0.28687166675978953, pmv_std: 0.3352624857075624, violation_rate: 0.11538461538461539, pmv_hours: 0.3027904695290169, discomfort_degree_hours: 0.025956523352707705, mean_occupied_temperature_c: 22.71746109927681 }, ZoneKpis { heating_kwh: 8.920162611242745, cooling_kwh: 4.041278231565972, occupied_steps: 52, pmv_mean: -0.2810520116706592, pmv_std: 0.2914137494099288, violation_rate: 0.11538461538461539, pmv_hours: 0.20490610872310713, discomfort_degree_hours: 0.0, mean_occupied_temperature_c: 22.657409337556267 }, ZoneKpis { heating_kwh: 19.545656438381833, cooling_kwh: 5.767331509977709, occupied_steps: 52, pmv_mean: -0.2398961663097323, pmv_std: 0.31668211287786, violation_rate: 0.1346153846153846, pmv_hours: 0.1379601177717446, discomfort_degree_hours: 0.004562157751490048, mean_occupied_temperature_c: 22.912754378155437 }, ZoneKpis { heating_kwh: 7.960908323907739, cooling_kwh: 4.037821215128008, occupied_steps: 52, pmv_mean: -0.3379562957630447, pmv_std: 0.2991763930163284, violation_rate: 0.15384615384615385, pmv_hours: 0.34108265274936556, discomfort_degree_hours: 0.002495316679747006, mean_occupied_temperature_c: 22.419953426863337 }, ZoneKpis { heating_kwh: 9.58964474859501, cooling_kwh: 23.920724543734725, occupied_steps: 52, pmv_mean: -0.020109556407889424, pmv_std: 0.2910794893522514, violation_rate: 0.038461538461538464, pmv_hours: 0.004379099386888768, discomfort_degree_hours: 0.17741470412455218, mean_occupied_temperature_c: 23.484830403868706 }], building: ZoneKpis { heating_kwh: 65.80426597413604, cooling_kwh: 43.060753082045565, occupied_steps: 260, pmv_mean: -0.233177139382223, pmv_std: 0.3266315872847475, violation_rate: 0.11153846153846154, pmv_hours: 0.9911184481601231, discomfort_degree_hours: 0.21042870190849694, mean_occupied_temperature_c: 22.83848172914411 }, hvac_electricity_kwh: 104.22904846494114, reward: -150.5864013077993, fallback_steps: 0 }",
    ),
    (
        "cem",
        "EpisodeKpis { steps: 96, zones: [ZoneKpis { heating_kwh: 17.24242720576223, cooling_kwh: 4.617168415901724, occupied_steps: 52, pmv_mean: -0.247548834707664, pmv_std: 0.2862706708458293, violation_rate: 0.038461538461538464, pmv_hours: 0.024568746144903342, discomfort_degree_hours: 0.01250914708410189, mean_occupied_temperature_c: 22.947143905890478 }, ZoneKpis { heating_kwh: 7.236723319479607, cooling_kwh: 3.3861115717202326, occupied_steps: 52, pmv_mean: -0.23397684652680587, pmv_std: 0.27263400089913364, violation_rate: 0.038461538461538464, pmv_hours: 0.01157448416054066, discomfort_degree_hours: 0.00466532354679039, mean_occupied_temperature_c: 22.919863219445652 }, ZoneKpis { heating_kwh: 16.062820885974467, cooling_kwh: 4.980157420561969, occupied_steps: 52, pmv_mean: -0.21817879497720388, pmv_std: 0.31055148595905474, violation_rate: 0.07692307692307693, pmv_hours: 0.09260654601352755, discomfort_degree_hours: 0.0, mean_occupied_temperature_c: 23.037861608255305 }, ZoneKpis { heating_kwh: 7.264798694197577, cooling_kwh: 3.5145990218467986, occupied_steps: 52, pmv_mean: -0.28402585970587935, pmv_std: 0.2453103473521947, violation_rate: 0.038461538461538464, pmv_hours: 0.032145986457718684, discomfort_degree_hours: 0.0, mean_occupied_temperature_c: 22.72147809146755 }, ZoneKpis { heating_kwh: 2.9398869969903343, cooling_kwh: 24.89263362276642, occupied_steps: 52, pmv_mean: -0.07516884282733842, pmv_std: 0.22350268930344597, violation_rate: 0.019230769230769232, pmv_hours: 0.005243442412954352, discomfort_degree_hours: 0.017163035238851876, mean_occupied_temperature_c: 23.241674501973634 }], building: ZoneKpis { heating_kwh: 50.74665710240419, cooling_kwh: 41.39067005279718, occupied_steps: 260, pmv_mean: -0.21177983574897827, pmv_std: 0.2787644762611956, violation_rate: 0.04230769230769231, pmv_hours: 0.1661392051896446, discomfort_degree_hours: 0.034337505869744156, mean_occupied_temperature_c: 22.97360426540652 }, hvac_electricity_kwh: 88.94732446545629, reward: -130.4676925297806, fallback_steps: 0 }",
    ),
];

#[test]
fn the_defaults_reproduce_the_kpis_and_rewards_bit_for_bit() {
    for ((name, scenario), (golden_name, golden)) in cases().into_iter().zip(GOLDEN) {
        assert_eq!(name, *golden_name);
        let explicit = Scenario::from_toml(&scenario.to_toml(), "<defaults written out>").unwrap();
        assert!(explicit.to_toml().contains("[reward]") && explicit.to_toml().contains("[baseline]"));
        for s in [scenario, explicit] {
            let run = mb2c::inprocess::run(&s, &mb2c::launch::run_id(&s)).unwrap();
            assert_eq!(format!("{:?}", run.kpis), *golden, "{name}");
        }
    }
}
