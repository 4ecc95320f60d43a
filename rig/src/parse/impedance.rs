//! The antagonistic pair's declared geometry (`[joints.pair_geometry]`, also the keys of
//! `[sim.joints.pair]`) and its impedance control (`[joints.impedance]`),
//! 002_c170167d71e28068.txt sec. 3.

use super::reader::{Issues, Range, Table};
use crate::types::{Impedance, PairGeometry, TorqueNetWeights, TrainedWeights};

/// The keys of [`PairGeometry`], read from `t` (which the caller finishes).
pub(crate) fn read_pair_geometry(issues: &mut Issues, t: &mut Table) -> Option<PairGeometry> {
    let disk = t.req_f64(
        issues,
        "disk_radius_mm",
        Range::open_closed(0.0, 500.0),
        "mm",
    );
    let anchor = t.req_f64(
        issues,
        "anchor_distance_mm",
        Range::open_closed(0.0, 5000.0),
        "mm",
    );
    let anchor = match (disk, anchor) {
        (Some(disk), Some(anchor)) if anchor <= disk => {
            let reason = format!("must be greater than disk_radius_mm (got {anchor} <= {disk})");
            t.report(issues, "anchor_distance_mm", reason);
            None
        }
        (_, anchor) => anchor,
    };
    let alpha = t.req_f64(issues, "alpha_deg", Range::FINITE, "deg");
    let gamma = t.req_f64(issues, "gamma_deg", Range::FINITE, "deg");
    let neutral = t.opt_f64(
        issues,
        "neutral_deg",
        Range::closed(-180.0, 180.0),
        "deg",
        0.0,
    );
    Some(PairGeometry {
        disk_radius_m: disk? / 1000.0,
        anchor_distance_m: anchor? / 1000.0,
        alpha_rad: alpha?.to_radians(),
        gamma_rad: gamma?.to_radians(),
        neutral_rad: neutral?.to_radians(),
    })
}

/// `[joints.pair_geometry]`.
pub(crate) fn read_pair_geometry_table(issues: &mut Issues, mut t: Table) -> Option<PairGeometry> {
    let geometry = read_pair_geometry(issues, &mut t);
    t.finish(issues);
    geometry
}

/// Any weight of a network: finite, and below a size that could only be a typo.
const WEIGHT: Range = Range::closed(-1e7, 1e7);

/// A network table: `published = "hip" | "knee"` (the weights of 002 sec. 3.2), or the
/// weights `w1` (12 numbers, row by row), `b1`, `w2`, `b2` with `trained_from`.
fn read_net(issues: &mut Issues, mut t: Table) -> Option<TrainedWeights> {
    let net = if t.has("published") {
        match t.req_choice(issues, "published", &["hip", "knee"]) {
            Some("hip") => Some(TrainedWeights {
                weights: TorqueNetWeights::PUBLISHED_HIP,
                source: "002_c170167d71e28068.txt sec. 3.2, hip".to_string(),
            }),
            Some(_) => Some(TrainedWeights {
                weights: TorqueNetWeights::PUBLISHED_KNEE,
                source: "002_c170167d71e28068.txt sec. 3.2, knee".to_string(),
            }),
            None => None,
        }
    } else {
        let w1 = t.req_f64_array::<12>(issues, "w1", WEIGHT, "");
        let b1 = t.req_f64_array::<4>(issues, "b1", WEIGHT, "");
        let w2 = t.req_f64_array::<4>(issues, "w2", WEIGHT, "");
        let b2 = t.req_f64(issues, "b2", WEIGHT, "");
        let source = t.req_str(issues, "trained_from").map(str::to_string);
        match (w1, b1, w2, b2, source) {
            (Some(w1), Some(b1), Some(w2), Some(b2), Some(source)) => Some(TrainedWeights {
                weights: TorqueNetWeights {
                    w1: core::array::from_fn(|i| [w1[3 * i], w1[3 * i + 1], w1[3 * i + 2]]),
                    b1,
                    w2,
                    b2,
                },
                source,
            }),
            _ => None,
        }
    };
    t.finish(issues);
    net
}

/// `[joints.impedance]`. `nominal_pa` is the pair's `nominal_pressure_mpa` in Pa when the
/// actuator was read, which `min_nominal_mpa` must stay below.
pub(crate) fn read_impedance(
    issues: &mut Issues,
    mut t: Table,
    nominal_pa: Option<f64>,
) -> Option<Impedance> {
    let torque_net = t
        .req_table(issues, "torque_net")
        .and_then(|n| read_net(issues, n));
    let filter = t.opt_f64(issues, "filter_hz", Range::closed(0.5, 50.0), "Hz", 5.0);
    let lead = t.opt_f64(
        issues,
        "feedforward_lead_ms",
        Range::closed(0.0, 500.0),
        "ms",
        0.0,
    );
    let learning_gain = t.opt_f64(issues, "learning_gain", Range::closed(0.0, 5.0), "", 0.0);
    let learning_lead = t.opt_f64(
        issues,
        "learning_lead_ms",
        Range::closed(0.0, 1000.0),
        "ms",
        0.0,
    );
    let ku = t.opt_f64(
        issues,
        "ku_kpa_per_nm",
        Range::closed(0.0, 1000.0),
        "kPa/(N m)",
        20.0,
    );
    let mut min_nominal = t.req_f64(issues, "min_nominal_mpa", Range::above(0.0), "MPa");
    if let (Some(min), Some(nominal)) = (min_nominal, nominal_pa)
        && min * 1e6 >= nominal
    {
        let reason = format!(
            "must be less than the actuator's nominal_pressure_mpa (got {min} >= {})",
            nominal * 1e-6
        );
        t.report(issues, "min_nominal_mpa", reason);
        min_nominal = None;
    }
    let smoothing = t.opt_f64(issues, "smoothing_s", Range::closed(0.0, 10.0), "s", 0.2);
    let spring = Range::closed(0.0, 1000.0);
    let k0 = t.opt_f64(issues, "k0_n_per_mm", spring, "N/mm", 0.691);
    let k1 = t.opt_f64(
        issues,
        "k1_n_per_mm_per_100kpa",
        spring,
        "N/mm per 100 kPa",
        1.096,
    );
    t.finish(issues);
    Some(Impedance {
        torque_net: torque_net?,
        filter_hz: filter?,
        feedforward_lead_s: lead? * 1e-3,
        learning_gain: learning_gain?,
        learning_lead_s: learning_lead? * 1e-3,
        ku_pa_per_nm: ku? * 1e3,
        min_nominal_pa: min_nominal? * 1e6,
        smoothing_s: smoothing?,
        k0_n_per_m: k0? * 1e3,
        // N/mm per 100 kPa = 1e3 N/m per 1e5 Pa.
        k1_n_per_m_per_pa: k1? * 1e-2,
    })
}
