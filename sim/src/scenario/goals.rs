//! The figures of a set of outcomes against the scenario goals, as one Markdown table.
//!
//! Owns: the goal values and the table. Must not: measure anything; it reads the metrics
//! JSON of [`super::Outcome`]s (so it works on any subset of the scenarios).

use super::Outcome;
use serde_json::Value;

/// Ripple removed (p-p and 12th harmonic), % at 300, 1000 and 2000 rpm.
pub const RIPPLE_REMOVED_PCT: [(f64, f64); 3] = [(300.0, 90.0), (1000.0, 80.0), (2000.0, 70.0)];
/// Current harmonics 5, 7, 11, 13 against the conventional PI, dB.
pub const HARMONICS_VS_PI_DB: f64 = -20.0;
/// q-axis step: samples to 90 % beyond the bound, and overshoot, %.
pub const STEP_SAMPLES_BEYOND_BOUND: f64 = 1.0;
pub const STEP_OVERSHOOT_PCT: f64 = 5.0;
/// Start-up torque overshoot, %.
pub const STARTUP_OVERSHOOT_PCT: f64 = 5.0;
/// Fixed point against f64, %.
pub const FIXED_VS_F64_PCT: f64 = 2.0;

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = match p.parse::<usize>() {
            Ok(i) => &x[i],
            Err(_) => &x[*p],
        };
    }
    x.as_f64().unwrap_or(f64::NAN)
}

fn met(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "not met"
    }
}

/// The table (empty when no outcome has a goal).
pub fn table(outcomes: &[Outcome]) -> String {
    let mut rows = String::new();
    let mut agreement: f64 = 0.0;
    for o in outcomes {
        let m = &o.metrics;
        match o.name {
            "ripple" => {
                for s in m["speeds"].as_array().into_iter().flatten() {
                    let rpm = num(s, &["rpm"]);
                    let goal = RIPPLE_REMOVED_PCT
                        .iter()
                        .find(|g| g.0 == rpm)
                        .map_or(f64::NAN, |g| g.1);
                    let (pp, h12) = (
                        num(s, &["removed_pp_pct", "fixed"]),
                        num(s, &["removed_h12_pct", "fixed"]),
                    );
                    rows += &format!(
                        "| ripple, {rpm} rpm, 150 Nm | p-p {:.2} Nm ({:.1} %), 12th {:.2} Nm: removed {pp:.1} % / {h12:.1} % | constant current: p-p {:.2} Nm, 12th {:.2} Nm | >= {goal} % removed | {} |\n",
                        num(s, &["proposed", "fixed", "pp_nm"]),
                        num(s, &["proposed", "fixed", "pp_pct"]),
                        num(s, &["proposed", "fixed", "h12_nm"]),
                        num(s, &["constant_current", "pp_nm"]),
                        num(s, &["constant_current", "h12_nm"]),
                        met(pp >= goal && h12 >= goal),
                    );
                    for k in ["mean_pct", "pp_pct", "h12_pct"] {
                        agreement = agreement.max(num(s, &["fixed_vs_f64", k]));
                    }
                }
            }
            "harmonics" => {
                let d: Vec<f64> = (0..4)
                    .map(|k| num(m, &["proposed_vs_pi_db", &k.to_string()]))
                    .collect();
                let a = |who: &[&str]| {
                    ["h5_a", "h7_a", "h11_a", "h13_a"]
                        .iter()
                        .map(|h| {
                            let mut p = who.to_vec();
                            p.push(h);
                            format!("{:.2}", num(m, &p))
                        })
                        .collect::<Vec<_>>()
                        .join(" / ")
                };
                let best = |f: &str, digits: usize| {
                    (0..4)
                        .map(|k| {
                            let x = num(m, &["pi_best_per_order", &k.to_string(), f]);
                            format!("{x:.digits$}")
                        })
                        .collect::<Vec<_>>()
                        .join(" / ")
                };
                let dropped: Vec<String> = m["pi_tunings"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter(|t| t["limit_cycle"].as_bool() == Some(true))
                    .map(|t| format!("{:.0}", num(t, &["bandwidth_hz"])))
                    .collect();
                let dropped = if dropped.is_empty() {
                    String::new()
                } else {
                    format!("; dropped for a limit cycle: {} Hz", dropped.join(", "))
                };
                rows += &format!(
                    "| phase-current harmonics 5 / 7 / 11 / 13, 1000 rpm | {} A: {:+.1} / {:+.1} / {:+.1} / {:+.1} dB against the best stable PI | best stable conventional PI per order: {} A (at {} Hz){dropped} | <= {HARMONICS_VS_PI_DB} dB each | {} |\n",
                    a(&["proposed", "fixed"]),
                    d[0],
                    d[1],
                    d[2],
                    d[3],
                    best("amplitude_a", 2),
                    best("bandwidth_hz", 0),
                    met(d.iter().all(|&x| x <= HARMONICS_VS_PI_DB)),
                );
                for k in 0..5 {
                    agreement = agreement.max(num(m, &["fixed_vs_f64_pct", &k.to_string()]));
                }
            }
            "step" => {
                for s in m["speeds"].as_array().into_iter().flatten() {
                    let rpm = num(s, &["rpm"]);
                    let p90 = num(s, &["proposed", "fixed", "figures", "samples_to_90"]);
                    let b90 = num(s, &["bound", "samples_to_90"]);
                    let ov = num(s, &["proposed", "fixed", "figures", "overshoot_pct"]);
                    rows += &format!(
                        "| q-axis step 0 -> 150 A, {rpm} rpm | 90 % in {p90} samples, overshoot {ov:.1} % | time-optimal bound {b90} samples; PI ({:.0} Hz) {} samples, {:.1} % | within {STEP_SAMPLES_BEYOND_BOUND} sample of the bound, < {STEP_OVERSHOOT_PCT} % | {} |\n",
                        num(s, &["pi_bandwidth_hz"]),
                        num(s, &["conventional_pi", "figures", "samples_to_90"]),
                        num(s, &["conventional_pi", "figures", "overshoot_pct"]),
                        met(p90 - b90 <= STEP_SAMPLES_BEYOND_BOUND && ov < STEP_OVERSHOOT_PCT),
                    );
                }
            }
            "startup" => {
                for s in m["speeds"].as_array().into_iter().flatten() {
                    let rpm = num(s, &["rpm"]);
                    let within =
                        s["run"]["fixed"]["within_declared_ranges"].as_bool() == Some(true);
                    let ov = num(s, &["run", "fixed", "torque_overshoot_pct"]);
                    rows += &format!(
                        "| start-up 0 -> 150 Nm, {rpm} rpm | peak abs(i) {:.1} A (iq {:.1} .. {:.1} A, id {:.1} .. {:.1} A), {} the declared ranges; torque overshoot {ov:.1} % | | within the declared ranges, overshoot < {STARTUP_OVERSHOOT_PCT} % | {} |\n",
                        num(s, &["run", "fixed", "peak_abs_i_a"]),
                        num(s, &["run", "fixed", "iq_min_a"]),
                        num(s, &["run", "fixed", "iq_max_a"]),
                        num(s, &["run", "fixed", "id_min_a"]),
                        num(s, &["run", "fixed", "id_max_a"]),
                        if within { "within" } else { "outside" },
                        met(within && ov < STARTUP_OVERSHOOT_PCT),
                    );
                }
            }
            "mismatch" => {
                for c in m["cases"].as_array().into_iter().flatten() {
                    for k in ["mean_pct", "pp_pct", "h12_pct"] {
                        agreement = agreement.max(num(c, &["ripple", "fixed_vs_f64", k]));
                    }
                }
            }
            _ => {}
        }
    }
    if rows.is_empty() {
        return rows;
    }
    rows += &format!(
        "| fixed point against f64 (ripple and harmonic figures of every run above) | largest difference {agreement:.2} % | | <= {FIXED_VS_F64_PCT} % | {} |\n",
        met(agreement <= FIXED_VS_F64_PCT)
    );
    format!(
        "| scenario | proposed controller (fixed point) | baseline, same run | goal | |\n|---|---|---|---|---|\n{rows}"
    )
}
