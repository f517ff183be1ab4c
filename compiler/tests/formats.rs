//! Every input format and form, ingested from real or realistic files: the FEMAG result file
//! against the CSV derived from it, (I, beta) grids resampled onto (id, iq), the inductance
//! form, MATLAB .mat (SciPy-written and written here) and JSON, against the CSV maps they were
//! made from; fitted grid steps, non-uniform angles, stray rows, noisy maps and their repairs.

use pmsmc::error::{Diagnostic, Kind, Note};
use pmsmc::model::{BehaviorModel, FluxMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "pmsmc-formats-{}-{}-{tag}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A complete spec around a `[tables]` section (with its columns), for `pole_pairs`.
fn spec_text(tables: &str, pole_pairs: u32, id: [f64; 2], iq: [f64; 2]) -> String {
    format!(
        r#"[controller]
name = "format test"
prefix = "fmt"
emit = ["torque-ripple", "current"]

{tables}

[machine]
pole_pairs = {pole_pairs}
resistance_ohm = 0.05

[sampling]
period_s = 100e-6

[inverter]
dc_link_v = 600.0

[ranges]
id_a = [{}, {}]
iq_a = [{}, {}]
speed_rpm = [-1000.0, 1000.0]
torque_nm = [-50.0, 450.0]

[torque_controller]
kp_a_per_nm = 0.2
ki_a_per_nm_s = 2000.0
id_ref_a = {}

[current_controller]
kp_d_v_per_a = 1.0
kp_q_v_per_a = 1.0
ki_d_v_per_a_s = 100.0
ki_q_v_per_a_s = 100.0

[target]
profile = "cortex-m4"
table_bits = 32
"#,
        id[0],
        id[1],
        iq[0],
        iq[1],
        0.5 * (id[0] + id[1])
    )
}

/// Write `files` (name, bytes) and the spec into a fresh folder; load and ingest.
fn ingest(
    tag: &str,
    spec: &str,
    files: &[(&str, &[u8])],
) -> Result<(FluxMap, Vec<Note>), Diagnostic> {
    let d = temp_dir(tag);
    for (name, bytes) in files {
        std::fs::write(d.join(name), bytes).unwrap();
    }
    let path = d.join("pmsmc.toml");
    std::fs::write(&path, spec).unwrap();
    let out = pmsmc::spec::load_all(&path).and_then(|(s, o)| pmsmc::ingest::load(&s, &o));
    let _ = std::fs::remove_dir_all(&d);
    out
}

fn load_example(spec: &str) -> (FluxMap, Vec<Note>) {
    let (s, o) = pmsmc::spec::load_all(&root().join(spec)).unwrap_or_else(|d| panic!("{d}"));
    pmsmc::ingest::load(&s, &o).unwrap_or_else(|d| panic!("{d}"))
}

fn all_notes(notes: &[Note]) -> String {
    notes
        .iter()
        .map(|n| n.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

// ----- FEMAG -----

/// The FEMAG result file and the CSV derived from it give the same map: the same grid, the
/// same torque values, and flux linkages within the file's printed precision. The phase flux
/// linkages are printed with 5 significant digits (|x| < 0.2 Vs: at most 5e-6 Vs of rounding
/// each), and psi_d, psi_q = 2/3 sum(psi_k cos/sin(...)), so the dq values from the BATCH file
/// differ from the exact ones by at most 2/3 * 3 * 5e-6 = 1e-5 Vs; the CSV prints psi_d, psi_q
/// with 6 significant digits (5e-7 Vs). Their difference is at most 1.05e-5 Vs.
#[test]
fn femag_file_agrees_with_the_csv_within_its_printed_precision() {
    let (csv, _) = load_example("examples/pm270l8/pmsmc.toml");
    let (fem, notes) = load_example("examples/pm270l8/pmsmc-femag.toml");
    assert_eq!(fem.id, csv.id);
    assert_eq!(fem.iq, csv.iq);
    assert_eq!(fem.theta, csv.theta);
    let dd = max_abs_diff(&fem.psi_d.data, &csv.psi_d.data);
    let dq = max_abs_diff(&fem.psi_q.data, &csv.psi_q.data);
    assert!(dd <= 1.05e-5 && dq <= 1.05e-5, "psi_d {dd:e}, psi_q {dq:e}");
    // The dq transform is not trivially equal: some values differ in the last CSV digits.
    assert!(dd > 0.0);
    assert_eq!(
        fem.torque, csv.torque,
        "the torque is the file's torque column"
    );
    let all = all_notes(&notes);
    assert!(
        all.contains("FEMAG result file (\"Fast Psid-Psiq-Identification\"): 37 operating points of 37 positions, p = 4"),
        "{all}"
    );
    assert!(all.contains("149.998 deg"), "{all}");
    // The whole pipeline compiles from the FEMAG file.
    pmsmc::compile(&root().join("examples/pm270l8/pmsmc-femag.toml"))
        .unwrap_or_else(|d| panic!("{d}"));
}

#[test]
fn femag_pole_pairs_must_match_the_spec() {
    let text = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc-femag.toml"))
        .unwrap()
        .replace("pole_pairs = 4", "pole_pairs = 3")
        .replace(
            "data/psidq-losses.BATCH",
            &root()
                .join("examples/pm270l8/data/psidq-losses.BATCH")
                .display()
                .to_string(),
        );
    let e = ingest("femag-pp", &text, &[]).unwrap_err();
    assert!(
        e.message.contains("the FEMAG file says 4 pole pairs"),
        "{e}"
    );
    assert_eq!(e.field.as_deref(), Some("machine.pole_pairs"));
}

/// The example's psid-q run with a partial last position, as FEMAG writes one when its
/// rotor step does not divide the period: the last row of every per-position table moved
/// from 90 to 88 deg mechanical (a short step of 0.5 deg after 87.5), its values those of
/// the next full step (90 deg). It is dropped with a note, and the map is the example's (whose
/// 90 deg row is the repeated period end, dropped too); `tables.positions = "strict"` refuses
/// it, naming the first table's line.
#[test]
fn femag_partial_last_position_is_dropped() {
    let original =
        std::fs::read_to_string(root().join("examples/pm270l8/data/psidq-losses.BATCH")).unwrap();
    let mut moved = 0;
    let mut first_line = None;
    let text: Vec<String> = original
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let cells: Vec<&str> = l.split('\t').collect();
            if cells.len() >= 7 && cells[0].trim() == "37" && cells[1].trim() == "90.000" {
                moved += 1;
                first_line.get_or_insert(k + 1);
                l.replacen("90.000", "88.000", 1)
            } else {
                l.to_string()
            }
        })
        .collect();
    // 37 operating points, 3 windings and a torque table each
    assert_eq!(moved, 37 * 4);
    let text = text.join("\n") + "\n";
    let spec = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc-femag.toml"))
        .unwrap()
        .replace("data/psidq-losses.BATCH", "partial.BATCH");
    let (map, notes) = ingest("partial", &spec, &[("partial.BATCH", text.as_bytes())])
        .unwrap_or_else(|d| panic!("{d}"));
    let (example, _) = load_example("examples/pm270l8/pmsmc-femag.toml");
    assert_eq!(map.theta, example.theta);
    assert_eq!(map.psi_d.data, example.psi_d.data);
    assert_eq!(map.psi_q.data, example.psi_q.data);
    assert_eq!(map.torque, example.torque);
    let all = all_notes(&notes);
    assert!(all.contains("dropped a partial position"), "{all}");
    assert!(all.contains("88 deg mechanical"), "{all}");
    let strict = spec.replace(
        "format = \"femag\"",
        "format = \"femag\"\npositions = \"strict\"",
    );
    let e = ingest(
        "partial-strict",
        &strict,
        &[("partial.BATCH", text.as_bytes())],
    )
    .unwrap_err();
    assert_eq!(e.kind, Kind::Input);
    assert!(
        e.file
            .as_ref()
            .is_some_and(|f| f.ends_with("partial.BATCH")),
        "{e}"
    );
    assert!(e.line.is_some(), "{e}");
    eprintln!("strict: {e} (first moved row at line {first_line:?})");
}

/// A FEMAG result file of `compiler/tests/fixtures/femag/`.
fn femag_fixture(name: &str) -> PathBuf {
    root().join("compiler/tests/fixtures/femag").join(name)
}

/// The PM270L8 controller spec of the example, reading `file` with nothing in `[tables]`
/// beyond the file and its format, with the current and torque ranges replaced.
fn femag_spec(file: &Path, ranges: &[(&str, &str)]) -> String {
    let mut text =
        std::fs::read_to_string(root().join("examples/pm270l8/pmsmc-femag.toml")).unwrap();
    let start = text.find("[tables]").unwrap();
    let end = text.find("[machine]").unwrap();
    text.replace_range(
        start..end,
        &format!(
            "[tables]\nfile = \"{}\"\nformat = \"femag\"\n\n",
            file.display()
        ),
    );
    for (key, value) in ranges {
        let at = text
            .find(&format!("\n{key} = "))
            .unwrap_or_else(|| panic!("{key}"));
        let eol = at + 1 + text[at + 1..].find('\n').unwrap();
        text.replace_range(at + 1..eol, &format!("{key} = {value}"));
    }
    text
}

/// The ldq run covers beta = -30..0 deg: its (id, iq) rectangle.
const LDQ_RANGES: [(&str, &str); 4] = [
    ("id_a", "[-80.0, 0.0]"),
    ("iq_a", "[140.0, 270.0]"),
    ("torque_nm", "[200.0, 340.0]"),
    ("speed_rpm", "[-2500.0, 2500.0]"),
];

fn load_spec_text(tag: &str, text: &str) -> Result<(FluxMap, Vec<Note>), Diagnostic> {
    ingest(tag, text, &[])
}

/// The mean over the rotor positions of `g` at current node (a, b).
fn position_mean(g: &pmsmc::model::Grid3, a: usize, b: usize) -> f64 {
    let n = g.dims[2];
    (0..n).map(|c| g.at(a, b, c)).sum::<f64>() / n as f64
}

/// Weights and derivative weights of the cubic through 4 uniform nodes k0..k0+3 (step h)
/// at `x` (position in nodes from the axis start).
fn lagrange4(u: f64, n: usize, h: f64) -> (usize, [f64; 4], [f64; 4]) {
    let k0 = (u.floor() as isize - 1).clamp(0, n as isize - 4) as usize;
    let t = u - k0 as f64;
    let (mut w, mut dw) = ([0.0; 4], [0.0; 4]);
    for j in 0..4 {
        let (mut num, mut den) = (1.0, 1.0);
        let mut dnum = 0.0;
        for m in 0..4 {
            if m == j {
                continue;
            }
            // d/dt of the product: sum over the left-out factor
            dnum = dnum * (t - m as f64) + num;
            num *= t - m as f64;
            den *= j as f64 - m as f64;
        }
        w[j] = num / den;
        dw[j] = dnum / den / h;
    }
    (k0, w, dw)
}

/// The position mean of `g` at (id, iq) by the bicubic (4 x 4 Lagrange) interpolation of the
/// node means of `map`, with its derivatives along id and iq.
fn bicubic(map: &FluxMap, g: &pmsmc::model::Grid3, id: f64, iq: f64) -> (f64, f64, f64) {
    let (ka, wa, dwa) = lagrange4(map.id.position(id), map.id.len, map.id.step);
    let (kb, wb, dwb) = lagrange4(map.iq.position(iq), map.iq.len, map.iq.step);
    let (mut v, mut vd, mut vq) = (0.0, 0.0, 0.0);
    for i in 0..4 {
        for j in 0..4 {
            let m = position_mean(g, ka + i, kb + j);
            v += wa[i] * wb[j] * m;
            vd += dwa[i] * wb[j] * m;
            vq += wa[i] * dwb[j] * m;
        }
    }
    (v, vd, vq)
}

/// FEMAG's own table of the ldq run ("Ld-Lq-Identification RMS-values": current rms, beta
/// deg, Ld, Lq, Psi_magn, Psi_d, Psi_q, Torque, per mm of the armature length), read here
/// independently of the front end: per row (I peak A, beta deg, psi_m, psi_d, psi_q peak
/// Vs, torque Nm) of the whole length.
fn femag_ldq_table(text: &str) -> Vec<[f64; 6]> {
    let length: f64 = text
        .lines()
        .find(|l| l.contains("Armature Length [mm]:"))
        .and_then(|l| l.split_whitespace().last())
        .unwrap()
        .parse()
        .unwrap();
    let table = &text[text.find("Ld-Lq-Identification RMS-values").unwrap()..];
    let table = &table[..table.find("Curr Id").unwrap()];
    let r2 = std::f64::consts::SQRT_2;
    table
        .lines()
        .map(|l| {
            l.split_whitespace()
                .filter_map(|w| w.parse::<f64>().ok())
                .collect::<Vec<_>>()
        })
        .filter(|v| v.len() == 8)
        .map(|v| {
            [
                v[0] * r2,
                v[1],
                v[4] * length * r2,
                v[5] * length * r2,
                v[6] * length * r2,
                v[7] * length,
            ]
        })
        .collect()
}

/// FEMAG's ldq run of the PM270L8 motor compiles with nothing in `[tables]` beyond the file
/// and `format = "femag"`: the run kind, FEMAG's beta convention and the (id, iq) rectangle
/// come from the file.
#[test]
fn femag_ldq_run_compiles_as_delivered() {
    let text = femag_spec(&femag_fixture("ldq.BATCH"), &LDQ_RANGES);
    let (map, notes) = load_spec_text("ldq", &text).unwrap_or_else(|d| panic!("{d}"));
    let all = all_notes(&notes);
    assert!(
        all.contains("FEMAG result file (\"Fast LD-LQ-Identification\"): 12 operating points"),
        "{all}"
    );
    assert!(all.contains("beta convention \"femag\""), "{all}");
    assert!(all.contains("held-out error"), "{all}");
    // beta = -30..0 deg leaves no rectangle with zero current inside the grid
    assert!(all.contains("it does not reach zero current"), "{all}");
    assert_eq!((map.id.start, map.id.end()), (-80.0, 0.0));
    assert_eq!((map.iq.start, map.iq.end()), (140.0, 270.0));
    assert_eq!(map.theta.len, 45);
    let d = temp_dir("ldq-compile");
    let path = d.join("pmsmc.toml");
    std::fs::write(&path, &text).unwrap();
    pmsmc::compile(&path).unwrap_or_else(|d| panic!("{d}"));
    let _ = std::fs::remove_dir_all(&d);
}

/// At the ldq run's own operating points I = 141.4 A (100 A rms), beta = 0 and -30 deg
/// (resampled onto a rectangle with them at two corners, so they are the file's nodes): the
/// map's position means against FEMAG's own table in the same file (flux 0.15 %, torque 0.3
/// %: the table prints 4 digits and its torque is FEMAG's own mean), and against the psid-q run of the same motor (`examples/pm270l8/`, bicubic
/// through its 40 A nodes): flux linkages, apparent inductances and torque within 3 %.
#[test]
fn femag_ldq_nodes_agree_with_femag_table_and_the_psidq_run() {
    let ldq_file = femag_fixture("ldq.BATCH");
    let mut text = femag_spec(
        &ldq_file,
        &[
            ("id_a", "[-70.0, 0.0]"),
            ("iq_a", "[123.0, 141.0]"),
            ("torque_nm", "[100.0, 180.0]"),
        ],
    );
    text = text.replace(
        "format = \"femag\"\n",
        "format = \"femag\"\nresample = { id_a = [-70.71068, 0.0], iq_a = [122.47449, 141.42136], \
         nodes = [2, 2] }\n",
    );
    let (ldq, _) = load_spec_text("ldq-nodes", &text).unwrap_or_else(|d| panic!("{d}"));
    let table = femag_ldq_table(&std::fs::read_to_string(&ldq_file).unwrap());
    let (psidq, _) = load_example("examples/pm270l8/pmsmc-femag.toml");
    let z = (
        psidq.id.position(0.0) as usize,
        psidq.iq.position(0.0) as usize,
    );
    let psi_m_psidq = position_mean(&psidq.psi_d, z.0, z.1);
    let psi_m_ldq = table[0][2];
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let mut lines = Vec::new();
    for (a, b, beta) in [(1usize, 1usize, 0.0f64), (0, 0, -30.0)] {
        let row = table
            .iter()
            .find(|r| (r[0] - 141.421).abs() < 0.01 && r[1] == beta)
            .unwrap();
        let (id, iq) = (ldq.id.node(a), ldq.iq.node(b));
        let (i, bt) = (id.hypot(iq), id.atan2(iq).to_degrees());
        assert!(
            (i - row[0]).abs() < 1e-3 && (bt - beta).abs() < 1e-3,
            "{i} {bt}"
        );
        let pd = position_mean(&ldq.psi_d, a, b);
        let pq = position_mean(&ldq.psi_q, a, b);
        let t = position_mean(ldq.torque.as_ref().unwrap(), a, b);
        // FEMAG's own table, same file
        let own = [rel(pd, row[3]), rel(pq, row[4]), rel(t, row[5])];
        // the psid-q run
        let (qd, _, _) = bicubic(&psidq, &psidq.psi_d, id, iq);
        let (qq, _, _) = bicubic(&psidq, &psidq.psi_q, id, iq);
        let (qt, _, _) = bicubic(&psidq, psidq.torque.as_ref().unwrap(), id, iq);
        let mut other = vec![("psi_q, Lq", rel(pq, qq)), ("torque", rel(t, qt))];
        // psi_d itself where id = 0; the apparent Ld elsewhere (psi_d is small there: 0.07 Vs
        // at beta = -30 deg, where 0.004 Vs is 5.6 % of it)
        if id == 0.0 {
            other.push(("psi_d", rel(pd, qd)));
        } else {
            other.push(("Ld", rel((pd - psi_m_ldq) / id, (qd - psi_m_psidq) / id)));
        }
        lines.push(format!(
            "beta {beta}: own table {:.3} / {:.3} / {:.3} %; psid-q {}",
            100.0 * own[0],
            100.0 * own[1],
            100.0 * own[2],
            other
                .iter()
                .map(|(n, e)| format!("{n} {:.2} %", 100.0 * e))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        assert!(
            own[0] < 1.5e-3 && own[1] < 1.5e-3 && own[2] < 3e-3,
            "{}",
            lines.join("; ")
        );
        assert!(other.iter().all(|&(_, e)| e < 0.03), "{}", lines.join("; "));
    }
    eprintln!("ldq nodes: {}", lines.join("; "));
}

/// The compiled controller's torque estimate at current node (a, b) of its map, through the
/// exact interpreter, at each of the map's rotor positions (the model current and the
/// previous command set to the node, the torque command `t_ref`).
fn torque_est_at_node(c: &pmsmc::Compiled, a: usize, b: usize, t_ref: f64) -> Vec<f64> {
    use pmsmc::ir::Ty;
    let p = &c.program;
    let (id, iq) = (c.map.id.node(a), c.map.iq.node(b));
    let out = p
        .outputs
        .iter()
        .position(|o| o.name == "torque_est")
        .unwrap();
    (0..c.map.theta.len)
        .map(|k| {
            let th = c.map.theta.node(k);
            let raw_th = ((th.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU)
                * 4294967296.0)
                .round() as u64 as u32;
            let inputs: Vec<i64> = p
                .inputs
                .iter()
                .map(|port| {
                    if port.ty == Ty::Angle {
                        return raw_th as i64;
                    }
                    let v = match port.name.as_str() {
                        "id" => id,
                        "iq" => iq,
                        "torque_ref" => t_ref,
                        _ => 0.0,
                    };
                    p.fmt(port.node).quantize(v.clamp(port.lo, port.hi))
                })
                .collect();
            let mut interp = pmsmc::interp::Interpreter::new(p);
            let mut state = interp.reset_state();
            for (s, st) in p.states.iter().enumerate() {
                let v = match st.name.as_str() {
                    "id_model" => id,
                    "iq_model" | "iq_ref_prev" => iq,
                    _ => continue,
                };
                state[s] = p.state_fmt(s).quantize(v);
            }
            let o = interp.step(&mut state, &inputs);
            p.fmt(p.outputs[out].value).to_f64(o[out])
        })
        .collect()
}

/// The compiled controller's torque estimate at the ldq run's operating point I = 141.4 A,
/// beta = 0 (id = 0, iq = 141.4 A: a node of the run, at a corner of the resampled grid),
/// through the exact interpreter at each of the run's rotor positions: its mean is within 1 %
/// of the torque FEMAG prints for that point in its own table (135.2 Nm), and each value
/// within 1 % of the largest torque of the file's own per-position torque there.
#[test]
fn femag_ldq_torque_estimate_matches_the_file() {
    let ldq_file = femag_fixture("ldq.BATCH");
    let mut text = femag_spec(
        &ldq_file,
        &[
            ("id_a", "[-70.71068, 0.0]"),
            ("iq_a", "[122.47449, 141.42136]"),
            ("torque_nm", "[100.0, 180.0]"),
        ],
    );
    text = text.replace(
        "format = \"femag\"\n",
        "format = \"femag\"\nresample = { id_a = [-70.71068, 0.0], iq_a = [122.47449, 141.42136], \
         nodes = [2, 2] }\n",
    );
    let d = temp_dir("ldq-torque");
    let path = d.join("pmsmc.toml");
    std::fs::write(&path, &text).unwrap();
    let c = pmsmc::compile(&path).unwrap_or_else(|d| panic!("{d}"));
    let _ = std::fs::remove_dir_all(&d);
    let table = femag_ldq_table(&std::fs::read_to_string(&ldq_file).unwrap());
    let femag_t = table
        .iter()
        .find(|r| (r[0] - 141.421).abs() < 0.01 && r[1] == 0.0)
        .unwrap()[5];
    let (a, b) = (c.map.id.len - 1, c.map.iq.len - 1);
    let (id, iq) = (c.map.id.node(a), c.map.iq.node(b));
    assert!(id == 0.0 && (iq - 141.42136).abs() < 1e-4, "{id} {iq}");
    let file_t = c.map.torque.as_ref().unwrap();
    let t_max = (0..c.map.theta.len).fold(0.0f64, |m, k| m.max(file_t.at(a, b, k).abs()));
    let est = torque_est_at_node(&c, a, b, femag_t);
    let sum: f64 = est.iter().sum();
    let worst =
        (0..c.map.theta.len).fold(0.0f64, |m, k| m.max((est[k] - file_t.at(a, b, k)).abs()));
    let mean = sum / c.map.theta.len as f64;
    let e_mean = (mean - femag_t).abs() / femag_t;
    eprintln!(
        "torque_est at id = 0, iq = 141.42 A: mean {mean:.3} Nm against FEMAG's {femag_t:.3} \
         Nm ({:.3} %); per position within {worst:.3} Nm of the file's ({:.3} % of its \
         largest, {t_max:.2} Nm)",
        100.0 * e_mean,
        100.0 * worst / t_max
    );
    assert!(e_mean < 0.01, "{mean} against {femag_t}");
    assert!(worst < 0.01 * t_max, "{worst} of {t_max}");
}

/// The ldq run and the psid-q run (`examples/pm270l8/data/psidq-losses.BATCH`) are two FEMAG
/// runs of the same motor. On the ldq map's nodes that the psid-q grid also covers (iq <= 200
/// A), the position means of the ldq map (resampled from (I, beta)) are compared with the
/// psid-q map's (bicubic through its 40 A nodes, whose own error there is below 0.1 %):
/// psi_q and the apparent inductances Lq = psi_q / iq, Ld = (psi_d - psi_m) / id (psi_m each
/// run's no-load flux; for the ldq run the one FEMAG prints in its own table), the torque,
/// and the incremental inductances dpsi_d/did, dpsi_q/diq (central differences of the ldq
/// map, the cubic's derivative of the psid-q map).
#[test]
fn femag_ldq_run_agrees_with_the_psidq_run_of_the_same_motor() {
    let ldq_file = femag_fixture("ldq.BATCH");
    let (ldq, _) = load_spec_text("ldq-vs", &femag_spec(&ldq_file, &LDQ_RANGES))
        .unwrap_or_else(|d| panic!("{d}"));
    let (psidq, _) = load_example("examples/pm270l8/pmsmc-femag.toml");
    let psi_m_ldq = femag_ldq_table(&std::fs::read_to_string(&ldq_file).unwrap())[0][2];
    let z = (
        psidq.id.position(0.0) as usize,
        psidq.iq.position(0.0) as usize,
    );
    let psi_m_psidq = position_mean(&psidq.psi_d, z.0, z.1);
    let t_ldq = ldq.torque.as_ref().unwrap();
    let t_psidq = psidq.torque.as_ref().unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let mut worst: Vec<(f64, String)> = vec![(0.0, String::new()); 6];
    let mut put = |k: usize, e: f64, at: String| {
        if e > worst[k].0 {
            worst[k] = (e, at);
        }
    };
    let mut points = 0;
    for a in 0..ldq.id.len {
        for b in 0..ldq.iq.len {
            let (id, iq) = (ldq.id.node(a), ldq.iq.node(b));
            if iq > psidq.iq.end() {
                continue;
            }
            points += 1;
            let at = format!("id = {id} A, iq = {iq:.2} A");
            let (pd, pdd, _) = bicubic(&psidq, &psidq.psi_d, id, iq);
            let (pq, _, pqq) = bicubic(&psidq, &psidq.psi_q, id, iq);
            let (t, _, _) = bicubic(&psidq, t_psidq, id, iq);
            let (ld_pd, ld_pq) = (
                position_mean(&ldq.psi_d, a, b),
                position_mean(&ldq.psi_q, a, b),
            );
            put(0, rel(ld_pq, pq), at.clone());
            if id != 0.0 {
                put(
                    1,
                    rel((ld_pd - psi_m_ldq) / id, (pd - psi_m_psidq) / id),
                    at.clone(),
                );
            }
            put(2, rel(position_mean(t_ldq, a, b), t), at.clone());
            if a > 0 && a + 1 < ldq.id.len {
                let ldd = (position_mean(&ldq.psi_d, a + 1, b)
                    - position_mean(&ldq.psi_d, a - 1, b))
                    / (2.0 * ldq.id.step);
                put(3, rel(ldd, pdd), at.clone());
            }
            if b > 0 && b + 1 < ldq.iq.len {
                let lqq = (position_mean(&ldq.psi_q, a, b + 1)
                    - position_mean(&ldq.psi_q, a, b - 1))
                    / (2.0 * ldq.iq.step);
                put(4, rel(lqq, pqq), at.clone());
            }
        }
    }
    put(5, rel(psi_m_ldq, psi_m_psidq), "no load".to_string());
    let names = ["psi_q (and Lq)", "Ld", "torque", "Ldd", "Lqq", "psi_m"];
    let report: Vec<String> = names
        .iter()
        .zip(&worst)
        .map(|(n, (e, at))| format!("{n} {:.2} % at {at}", 100.0 * e))
        .collect();
    eprintln!(
        "ldq against psid-q at {points} points: {}",
        report.join("; ")
    );
    assert_eq!(points, 15);
    // Measured: psi_q 0.79 %, Ld 7.55 %, torque 3.40 %, Ldd 2.97 %, Lqq 6.50 %, psi_m 1.06 %.
    // The larger ones are between the ldq run's two current steps (141 and 283 A), where
    // the cubic in I has no node; at the run's own nodes the runs agree within 1.2 %
    // (`femag_ldq_nodes_agree_with_femag_table_and_the_psidq_run`).
    for (k, limit) in [
        (0, 0.015),
        (1, 0.10),
        (2, 0.05),
        (3, 0.05),
        (4, 0.10),
        (5, 0.015),
    ] {
        assert!(worst[k].0 < limit, "{}: {}", names[k], report.join("; "));
    }
}

// ----- (I, beta) -----

/// A smooth saturating machine with position harmonics; torque from the identity plus a
/// zero-mean ripple. p = 4.
fn machine(id: f64, iq: f64, th: f64) -> (f64, f64, f64) {
    let pd = 0.16 + 4e-4 * id - 1e-7 * iq * iq + 0.002 * (6.0 * th).cos();
    let pq =
        1e-3 * iq / (1.0 + (iq / 300.0).powi(2)).sqrt() - 2e-7 * id * iq + 0.002 * (6.0 * th).sin();
    let t = 6.0 * (pd * iq - pq * id) + 3.0 * (6.0 * th).cos();
    (pd, pq, t)
}

const N_TH: usize = 12;

/// The machine on a polar grid: I = 0..400 A step 40, beta = 0..90 deg step 9 (from-q).
fn polar_csv() -> String {
    let mut s = String::from("I_A,beta_deg,theta_deg,psi_d_Vs,psi_q_Vs,T_Nm\n");
    for a in 0..=10 {
        for b in 0..=10 {
            let (i, beta) = (40.0 * a as f64, 9.0 * b as f64);
            let (id, iq) = (-i * beta.to_radians().sin(), i * beta.to_radians().cos());
            for c in 0..N_TH {
                let th = (360.0 / N_TH as f64 * c as f64).to_radians();
                let (pd, pq, t) = machine(id, iq, th);
                s.push_str(&format!("{i},{beta},{},{pd:.9},{pq:.9},{t:.6}\n", 30 * c));
            }
        }
    }
    s
}

fn polar_spec(beta: &str, resample: &str) -> String {
    spec_text(
        &format!(
            r#"[tables]
file = "polar.csv"
beta = "{beta}"
resample = {resample}

[tables.columns]
i = {{ name = "I_A", unit = "A" }}
beta = {{ name = "beta_deg", unit = "deg" }}
theta = {{ name = "theta_deg", unit = "deg" }}
psi_d = {{ name = "psi_d_Vs", unit = "Vs" }}
psi_q = {{ name = "psi_q_Vs", unit = "Vs" }}
torque = {{ name = "T_Nm", unit = "Nm" }}"#
        ),
        4,
        [-220.0, 20.0],
        [-20.0, 220.0],
    )
}

const RESAMPLE: &str = "{ id_a = [-200.0, 0.0], iq_a = [0.0, 200.0], nodes = [11, 11] }";

#[test]
fn polar_grid_is_resampled_with_a_c1_method() {
    let text = polar_csv();
    let (map, notes) = ingest(
        "polar",
        &polar_spec("from-q", RESAMPLE),
        &[("polar.csv", text.as_bytes())],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!((map.id.len, map.iq.len, map.theta.len), (11, 11, N_TH));
    assert_eq!((map.id.start, map.id.step), (-200.0, 20.0));
    let (mut ed, mut et, mut tmax) = (0.0f64, 0.0f64, 0.0f64);
    for a in 0..11 {
        for b in 0..11 {
            for c in 0..N_TH {
                let (id, iq) = (map.id.node(a), map.iq.node(b));
                let (pd, pq, t) = machine(id, iq, map.theta.node(c));
                ed = ed
                    .max((map.psi_d.at(a, b, c) - pd).abs())
                    .max((map.psi_q.at(a, b, c) - pq).abs());
                et = et.max((map.torque.as_ref().unwrap().at(a, b, c) - t).abs());
                tmax = tmax.max(t.abs());
            }
        }
    }
    // Cubic splines in beta, then a C1 curve in I from the no-load point: with 40 A and 9 deg
    // steps about 1e-4 Vs (0.04 % of the largest flux) at the worst node.
    assert!(ed < 2e-4, "flux resampling error {ed:e} Vs");
    assert!(
        et < 1e-3 * tmax,
        "torque resampling error {et} Nm of {tmax}"
    );
    // The incremental inductances (what a hand resampling gets wrong by 3 to 31 %) stay within
    // 2 % of the same differences of the exact machine.
    let model = BehaviorModel::derive(&map, 4).unwrap_or_else(|d| panic!("{d}"));
    let mut worst = 0.0f64;
    for a in 1..10 {
        for b in 1..10 {
            let (id, iq, th) = (map.id.node(a), map.iq.node(b), map.theta.node(0));
            let h = map.id.step;
            let ldd = (machine(id + h, iq, th).0 - machine(id - h, iq, th).0) / (2.0 * h);
            let lqq = (machine(id, iq + h, th).1 - machine(id, iq - h, th).1) / (2.0 * h);
            worst = worst
                .max((model.l_dd.samples.at(a, b, 0) - ldd).abs() / ldd)
                .max((model.l_qq.samples.at(a, b, 0) - lqq).abs() / lqq);
        }
    }
    assert!(worst < 0.02, "inductance error {worst}");
    let all = all_notes(&notes);
    assert!(all.contains("cubic splines (not-a-knot) in beta"), "{all}");
    assert!(all.contains("held-out error"), "{all}");
    assert!(all.contains("beta convention \"from-q\""), "{all}");
}

#[test]
fn polar_sign_convention_is_checked_against_the_torque() {
    let text = polar_csv();
    let e = ingest(
        "polar-conv",
        &polar_spec("from-d", RESAMPLE),
        &[("polar.csv", text.as_bytes())],
    )
    .unwrap_err();
    assert!(e.message.contains("set tables.beta = \"from-q\""), "{e}");
    assert_eq!(e.field.as_deref(), Some("tables.beta"));
}

#[test]
fn polar_grid_must_cover_the_rectangle() {
    let text = polar_csv();
    let big = "{ id_a = [-300.0, 0.0], iq_a = [0.0, 300.0], nodes = [7, 7] }";
    let e = ingest(
        "polar-cover",
        &polar_spec("from-q", big),
        &[("polar.csv", text.as_bytes())],
    )
    .unwrap_err();
    assert!(e.message.contains("does not cover the rectangle"), "{e}");
    assert!(
        e.message
            .contains("(id, iq) = (-300, 300) A is I = 424.264 A"),
        "{e}"
    );
}

// ----- inductance form -----

#[test]
fn inductance_form_becomes_flux() {
    // Ld, Lq, Psi of a saturating machine, 2-D.
    let mut s = String::from("id,iq,Ld_mH,Lq_mH,Psi_Vs\n");
    let f = |id: f64, iq: f64| {
        let ld = 0.4 / (1.0 + (iq / 400.0).powi(2));
        let lq = 1.0 / (1.0 + (iq / 300.0).powi(2)).sqrt();
        let psi = 0.16 - 2e-5 * iq.abs() + 0.0 * id;
        (ld, lq, psi)
    };
    for a in 0..=5 {
        for b in 0..=5 {
            let (id, iq) = (-40.0 * a as f64, 40.0 * b as f64);
            let (ld, lq, psi) = f(id, iq);
            s.push_str(&format!("{id},{iq},{ld},{lq},{psi}\n"));
        }
    }
    let spec = spec_text(
        r#"[tables]
file = "l.csv"
form = "inductance"

[tables.columns]
id = { name = "id", unit = "A" }
iq = { name = "iq", unit = "A" }
ld = { name = "Ld_mH", unit = "mH" }
lq = { name = "Lq_mH", unit = "mH" }
psi_m = { name = "Psi_Vs", unit = "Vs" }"#,
        4,
        [-220.0, 20.0],
        [-20.0, 220.0],
    );
    let (map, notes) =
        ingest("lform", &spec, &[("l.csv", s.as_bytes())]).unwrap_or_else(|d| panic!("{d}"));
    for a in 0..6 {
        for b in 0..6 {
            let (id, iq) = (map.id.node(a), map.iq.node(b));
            let (ld, lq, psi) = f(id, iq);
            assert!((map.psi_d.at(a, b, 0) - (ld * 1e-3 * id + psi)).abs() < 1e-12);
            assert!((map.psi_q.at(a, b, 0) - lq * 1e-3 * iq).abs() < 1e-12);
        }
    }
    let all = all_notes(&notes);
    assert!(
        all.contains("inductance form converted to flux linkages"),
        "{all}"
    );
    assert!(all.contains("6 rows at id = 0"), "{all}");
}

// ----- MATLAB .mat and JSON -----

fn baldor_csv_map() -> FluxMap {
    load_example("examples/baldor/pmsmc.toml").0
}

fn baldor_spec(file: &str, format: &str, names: [&str; 4], extra: &str) -> String {
    spec_text(
        &format!(
            r#"[tables]
file = "{file}"
format = "{format}"
{extra}

[tables.columns]
id = {{ name = "{}", unit = "A" }}
iq = {{ name = "{}", unit = "A" }}
psi_d = {{ name = "{}", unit = "Vs" }}
psi_q = {{ name = "{}", unit = "Vs" }}"#,
            names[0], names[1], names[2], names[3]
        ),
        2,
        [-20.0, 20.0],
        [-26.0, 26.0],
    )
}

#[test]
fn mat_meshgrid_from_scipy_equals_the_csv() {
    let csv = baldor_csv_map();
    let bytes =
        std::fs::read(root().join("compiler/tests/fixtures/formats/baldor_meshgrid.mat")).unwrap();
    let (map, _) = ingest(
        "mat-mesh",
        &baldor_spec("m.mat", "mat", ["Id", "Iq", "Fd", "Fq"], ""),
        &[("m.mat", &bytes)],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(
        (map.id.clone(), map.iq.clone()),
        (csv.id.clone(), csv.iq.clone())
    );
    assert_eq!(map.psi_d.data, csv.psi_d.data);
    assert_eq!(map.psi_q.data, csv.psi_q.data);
}

#[test]
fn mat_gridded_from_scipy_equals_the_csv() {
    let csv = baldor_csv_map();
    let bytes =
        std::fs::read(root().join("compiler/tests/fixtures/formats/baldor_grid.mat")).unwrap();
    let (map, _) = ingest(
        "mat-grid",
        &baldor_spec("g.mat", "mat", ["id_A", "iq_A", "psi_d", "psi_q"], ""),
        &[("g.mat", &bytes)],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(map.psi_d.data, csv.psi_d.data);
    assert_eq!(map.psi_q.data, csv.psi_q.data);
    // A variable that is not in the file is named with what the file has.
    let e = ingest(
        "mat-missing",
        &baldor_spec("g.mat", "mat", ["id_A", "iq_A", "Psi_d", "psi_q"], ""),
        &[("g.mat", &bytes)],
    )
    .unwrap_err();
    assert!(
        e.message.contains("no variable named `Psi_d`") && e.message.contains("psi_d"),
        "{e}"
    );
}

/// A minimal MATLAB level-5 writer (uncompressed double matrices), for 3-D maps.
pub fn mat5(vars: &[(&str, Vec<usize>, Vec<f64>)]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut header = b"MATLAB 5.0 MAT-file, written by the pmsmc tests".to_vec();
    header.resize(116, b' ');
    out.extend_from_slice(&header);
    out.extend_from_slice(&[0u8; 8]); // subsystem offset
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    let pad8 = |v: &mut Vec<u8>| {
        while v.len() & 7 != 0 {
            v.push(0);
        }
    };
    for (name, dims, data) in vars {
        let mut body = Vec::new();
        // Array flags: miUINT32, 8 bytes: class mxDOUBLE_CLASS (6).
        body.extend_from_slice(&6u32.to_le_bytes());
        body.extend_from_slice(&8u32.to_le_bytes());
        body.extend_from_slice(&6u32.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        // Dimensions: miINT32.
        body.extend_from_slice(&5u32.to_le_bytes());
        body.extend_from_slice(&(4 * dims.len() as u32).to_le_bytes());
        for d in dims {
            body.extend_from_slice(&(*d as i32).to_le_bytes());
        }
        pad8(&mut body);
        // Name: miINT8.
        body.extend_from_slice(&1u32.to_le_bytes());
        body.extend_from_slice(&(name.len() as u32).to_le_bytes());
        body.extend_from_slice(name.as_bytes());
        pad8(&mut body);
        // Real part: miDOUBLE.
        body.extend_from_slice(&9u32.to_le_bytes());
        body.extend_from_slice(&(8 * data.len() as u32).to_le_bytes());
        for v in data {
            body.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&14u32.to_le_bytes());
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend_from_slice(&body);
    }
    out
}

/// The PM270L8 map (from the CSV) as 3-D .mat arrays over (id, iq, theta), column-major.
fn pm270_mat() -> (FluxMap, Vec<u8>) {
    let (map, _) = load_example("examples/pm270l8/pmsmc.toml");
    let [n0, n1, n2] = map.psi_d.dims;
    let col_major = |grid: &pmsmc::model::Grid3| {
        let mut v = Vec::with_capacity(n0 * n1 * n2);
        for c in 0..n2 {
            for b in 0..n1 {
                for a in 0..n0 {
                    v.push(grid.at(a, b, c));
                }
            }
        }
        v
    };
    let ids: Vec<f64> = (0..n0).map(|k| map.id.node(k)).collect();
    let iqs: Vec<f64> = (0..n1).map(|k| map.iq.node(k)).collect();
    let ths: Vec<f64> = (0..n2).map(|k| map.theta.node(k).to_degrees()).collect();
    let bytes = mat5(&[
        ("id", vec![1, n0], ids),
        ("iq", vec![1, n1], iqs),
        ("theta", vec![n2, 1], ths),
        ("psi_d", vec![n0, n1, n2], col_major(&map.psi_d)),
        ("psi_q", vec![n0, n1, n2], col_major(&map.psi_q)),
        (
            "T",
            vec![n0, n1, n2],
            col_major(map.torque.as_ref().unwrap()),
        ),
    ]);
    (map, bytes)
}

fn pm270_array_spec(file: &str, format: &str, dims: &str) -> String {
    spec_text(
        &format!(
            r#"[tables]
file = "{file}"
format = "{format}"
{dims}

[tables.columns]
id = {{ name = "id", unit = "A" }}
iq = {{ name = "iq", unit = "A" }}
theta = {{ name = "theta", unit = "deg" }}
psi_d = {{ name = "psi_d", unit = "Vs" }}
psi_q = {{ name = "psi_q", unit = "Vs" }}
torque = {{ name = "T", unit = "Nm" }}"#
        ),
        4,
        [-250.0, 50.0],
        [-50.0, 250.0],
    )
}

#[test]
fn mat_3d_gridded_round_trips() {
    let (csv, bytes) = pm270_mat();
    // 6 id and 6 iq nodes: the lengths cannot tell the order.
    let e = ingest(
        "mat3-amb",
        &pm270_array_spec("p.mat", "mat", ""),
        &[("p.mat", &bytes)],
    )
    .unwrap_err();
    assert!(e.message.contains("set tables.dims"), "{e}");
    let (map, _) = ingest(
        "mat3",
        &pm270_array_spec("p.mat", "mat", "dims = [\"id\", \"iq\", \"theta\"]"),
        &[("p.mat", &bytes)],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(map.psi_d.data, csv.psi_d.data);
    assert_eq!(map.torque, csv.torque);
    assert_eq!(map.theta, csv.theta);
}

#[test]
fn json_gridded_equals_the_csv() {
    let (csv, _) = load_example("examples/pm270l8/pmsmc.toml");
    let [n0, n1, n2] = csv.psi_d.dims;
    let nested = |grid: &pmsmc::model::Grid3| {
        let a: Vec<String> = (0..n0)
            .map(|a| {
                let b: Vec<String> = (0..n1)
                    .map(|b| {
                        let c: Vec<String> =
                            (0..n2).map(|c| format!("{:?}", grid.at(a, b, c))).collect();
                        format!("[{}]", c.join(","))
                    })
                    .collect();
                format!("[{}]", b.join(","))
            })
            .collect();
        format!("[{}]", a.join(","))
    };
    let vec = |v: Vec<f64>| {
        format!(
            "[{}]",
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    let json = format!(
        r#"{{"source": "PM270L8", "id": {}, "iq": {}, "theta": {}, "psi_d": {}, "psi_q": {}, "T": {}}}"#,
        vec((0..n0).map(|k| csv.id.node(k)).collect()),
        vec((0..n1).map(|k| csv.iq.node(k)).collect()),
        vec((0..n2).map(|k| csv.theta.node(k).to_degrees()).collect()),
        nested(&csv.psi_d),
        nested(&csv.psi_q),
        nested(csv.torque.as_ref().unwrap())
    );
    let (map, _) = ingest(
        "json",
        &pm270_array_spec("p.json", "json", "dims = [\"id\", \"iq\", \"theta\"]"),
        &[("p.json", json.as_bytes())],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(map.psi_d.data, csv.psi_d.data);
    assert_eq!(map.torque, csv.torque);
    // Bad JSON names its line and column.
    let e = ingest(
        "json-bad",
        &pm270_array_spec("p.json", "json", ""),
        &[("p.json", b"{\n  \"id\": [1, 2,,]\n}")],
    )
    .unwrap_err();
    assert_eq!(e.line, Some(2), "{e}");
}

// ----- grids, angles, stray rows, noise -----

/// The issue's 33 x 32 resample of PM270L8: iq step 200/31 A written to 6 decimals keeps its
/// fitted step instead of being rounded to 6.45 A.
#[test]
fn grid_steps_are_fitted_not_rounded() {
    let mut s = String::from("id,iq,psi_d,psi_q\n");
    for a in 0..33 {
        for b in 0..32 {
            let (id, iq) = (-200.0 + 6.25 * a as f64, 200.0 / 31.0 * b as f64);
            let (pd, pq, _) = machine(id, iq, 0.0);
            s.push_str(&format!("{id:.6},{iq:.6},{pd:.9},{pq:.9}\n"));
        }
    }
    let spec = spec_text(
        r#"[tables]
file = "r.csv"

[tables.columns]
id = { name = "id", unit = "A" }
iq = { name = "iq", unit = "A" }
psi_d = { name = "psi_d", unit = "Vs" }
psi_q = { name = "psi_q", unit = "Vs" }"#,
        4,
        [-220.0, 20.0],
        [-20.0, 220.0],
    );
    let (map, notes) =
        ingest("fit", &spec, &[("r.csv", s.as_bytes())]).unwrap_or_else(|d| panic!("{d}"));
    assert!(
        (map.iq.step - 200.0 / 31.0).abs() < 1e-6,
        "step {}",
        map.iq.step
    );
    assert_eq!(map.id.step, 6.25);
    let all = all_notes(&notes);
    assert!(!all.contains("largest 0.05"), "{all}");
}

fn real_lines() -> Vec<String> {
    std::fs::read_to_string(root().join("examples/pm270l8/data/psidq_theta.csv"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn pm270_csv_spec(file: &str, extra: &str) -> String {
    let text = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc.toml")).unwrap();
    let text = text.replace(
        "file = \"data/psidq_theta.csv\"",
        &format!("file = \"{file}\"\n{extra}"),
    );
    text
}

#[test]
fn non_uniform_angles_name_the_actual_steps() {
    // Every run's last position moved from 90 to 88 deg mechanical (352 el.): the positions
    // are 0, 2.5, ..., 87.5 and 88 deg, no longer uniform.
    let ls = real_lines();
    let mut out = vec![ls[0].clone()];
    for l in &ls[1..] {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        if f[3] == "90.000" {
            f[3] = "88.000".into();
            let el: f64 = f[4].parse().unwrap();
            f[4] = format!("{:.3}", el - 8.0);
        }
        out.push(f.join(","));
    }
    let text = out.join("\n") + "\n";
    let e = ingest(
        "angles",
        &pm270_csv_spec("t.csv", ""),
        &[("t.csv", text.as_bytes())],
    )
    .unwrap_err();
    assert!(
        e.message
            .contains("the steps (electrical) are 10 deg 35 times"),
        "{e}"
    );
    assert!(e.message.contains("2 deg once"), "{e}");
}

#[test]
fn stray_current_rows_are_named() {
    let mut ls = real_lines();
    // Line 75 (the last row of point 1, id = -200 A) with id = -190 A.
    let mut f: Vec<String> = ls[74].split(',').map(str::to_string).collect();
    f[1] = "-190.000".into();
    ls[74] = f.join(",");
    let text = ls.join("\n") + "\n";
    let e = ingest(
        "stray",
        &pm270_csv_spec("t.csv", ""),
        &[("t.csv", text.as_bytes())],
    )
    .unwrap_err();
    assert!(
        e.message.contains("stray id values: -190 A (line 75)"),
        "{e}"
    );
    assert_eq!(e.line, Some(75));
}

/// The measured Baldor map with two values pushed the wrong way: every node that breaks the
/// check is listed with its lines; `tables.repair` fixes it and says how much it changed.
#[test]
fn noisy_map_lists_every_bad_node_and_repairs() {
    let text = std::fs::read_to_string(root().join("examples/baldor/data/flux_map.csv")).unwrap();
    let mut ls: Vec<String> = text.lines().map(str::to_string).collect();
    // Line L is id = -20 + 2 ((L-2) / 27), iq = -26 + 2 ((L-2) % 27). Push psi_d of the node
    // id = 0, iq = 0 (line 2 + 10*27 + 13 = 285) up by 0.5 Vs and psi_q of id = 10, iq = 10
    // (line 2 + 15*27 + 18 = 425) down by 1 Vs.
    let bump = |ls: &mut Vec<String>, line: usize, col: usize, by: f64| {
        let mut f: Vec<String> = ls[line - 1].split(',').map(str::to_string).collect();
        let v: f64 = f[col].parse().unwrap();
        f[col] = format!("{}", v + by);
        ls[line - 1] = f.join(",");
    };
    bump(&mut ls, 285, 2, 0.5);
    bump(&mut ls, 425, 3, -1.0);
    let noisy = ls.join("\n") + "\n";
    let spec = |extra: &str| {
        std::fs::read_to_string(root().join("examples/baldor/pmsmc.toml"))
            .unwrap()
            .replace(
                "file = \"data/flux_map.csv\"",
                &format!("file = \"n.csv\"\n{extra}"),
            )
    };
    let e = ingest("noisy", &spec(""), &[("n.csv", noisy.as_bytes())]).unwrap_err();
    assert_eq!(e.kind, Kind::Input);
    // The node below the raised one (id = -2 A) and above it (id = 2 A) see a falling psi_d.
    assert!(e.message.contains("id = 2 A, iq = 0 A: dpsi_d/did"), "{e}");
    assert!(e.message.contains("lines 285, 339"), "{e}");
    assert!(e.message.contains("id = 10 A, iq = 8 A: dpsi_q/diq"), "{e}");
    assert!(e.message.contains("lines 423, 425"), "{e}");
    assert!(e.message.contains("tables.repair"), "{e}");
    assert!(!e.message.contains('\n'));
    let repaired = ingest(
        "smoothed",
        &spec("repair = \"smooth\""),
        &[("n.csv", noisy.as_bytes())],
    );
    let (map, notes) = repaired.unwrap_or_else(|d| panic!("{d}"));
    BehaviorModel::derive(&map, 2).unwrap_or_else(|d| panic!("{d}"));
    let all = all_notes(&notes);
    assert!(
        all.contains("tables.repair = \"smooth\"") && all.contains("largest change psi_d"),
        "{all}"
    );
    // The monotone repair makes psi_d rise along id and psi_q along iq; the negative
    // determinants the cross-coupling noise leaves are still refused, and named.
    let e = ingest(
        "monotone",
        &spec("repair = \"monotone\""),
        &[("n.csv", noisy.as_bytes())],
    )
    .unwrap_err();
    assert!(
        e.message
            .contains("even after tables.repair = \"monotone\""),
        "{e}"
    );
    assert!(
        !e.message.contains(": dpsi_d/did =") && !e.message.contains(": dpsi_q/diq ="),
        "{e}"
    );
    // On the diagonal noise alone it succeeds.
    let mut ls2: Vec<String> = text.lines().map(str::to_string).collect();
    bump(&mut ls2, 285, 2, 0.5);
    let diag = ls2.join("\n") + "\n";
    let (map, notes) = ingest(
        "monotone-ok",
        &spec("repair = \"monotone\""),
        &[("n.csv", diag.as_bytes())],
    )
    .unwrap_or_else(|d| panic!("{d}"));
    BehaviorModel::derive(&map, 2).unwrap_or_else(|d| panic!("{d}"));
    assert!(all_notes(&notes).contains("isotonic regression"));
}

/// Inputs the fuzzers found (compiler/tests/fixtures/formats/fuzz-*): each an input error,
/// no panic.
#[test]
fn fuzz_findings_are_input_errors() {
    let dir = root().join("compiler/tests/fixtures/formats");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("fuzz-") {
            continue;
        }
        let bytes = std::fs::read(&p).unwrap();
        let format = name.rsplit('.').next().unwrap_or("");
        let spec = baldor_spec(
            &format!("in.{format}"),
            format,
            ["id_A", "iq_A", "psi_d", "psi_q"],
            "",
        );
        let e = ingest("fuzz", &spec, &[(&format!("in.{format}"), &bytes)]).unwrap_err();
        assert_eq!(e.kind, Kind::Input, "{name}: {e}");
        n += 1;
    }
    assert!(n >= 1);
}

/// The mean of the `Torque` column of the `n`-th per-position torque table under the result
/// header "Results for {what}" whose value is `value` (the section that holds torque tables),
/// without its last row (a repeated period end or a partial position), read here
/// independently of the front end; with the tables' positions.
fn femag_torque_column_mean(text: &str, what: &str, value: f64, n: usize) -> (f64, usize) {
    let lines: Vec<&str> = text.lines().collect();
    let mut tables: Vec<Vec<f64>> = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let Some(rest) = l.trim().strip_prefix(&format!("Results for {what}")) else {
            continue;
        };
        let v: f64 = rest.split(':').nth(1).unwrap().trim().parse().unwrap();
        if (v - value).abs() > 1e-6 {
            continue;
        }
        tables.clear();
        let mut j = i + 1;
        while j < lines.len() && !lines[j].trim().starts_with("Results for") {
            let h: Vec<&str> = lines[j].split_whitespace().collect();
            if h.last() == Some(&"Torque") && h.contains(&"Angle") {
                let mut col = Vec::new();
                let mut k = j + 2;
                while let Some(row) = lines.get(k).and_then(|r| {
                    let v: Vec<f64> = r
                        .split_whitespace()
                        .map_while(|w| w.parse::<f64>().ok())
                        .collect();
                    (v.len() >= 7).then_some(v)
                }) {
                    col.push(row[row.len() - 1]);
                    k += 1;
                }
                tables.push(col);
                j = k;
            }
            j += 1;
        }
        if tables.len() > n {
            break;
        }
    }
    let col = &tables[n];
    let m = col.len() - 1;
    (col[..m].iter().sum::<f64>() / m as f64, m)
}

/// The per-position torque of one node: the map's, against the torque estimate of the compiled
/// controller; returns the estimate's mean and its worst per-position difference as a share of
/// the node's largest |torque|.
fn torque_est_against_map(c: &pmsmc::Compiled, a: usize, b: usize, t_ref: f64) -> (f64, f64) {
    let est = torque_est_at_node(c, a, b, t_ref);
    let t = c.map.torque.as_ref().unwrap();
    let n = c.map.theta.len;
    let t_max = (0..n).fold(0.0f64, |m, k| m.max(t.at(a, b, k).abs()));
    let worst = (0..n).fold(0.0f64, |m, k| m.max((est[k] - t.at(a, b, k)).abs()));
    (est.iter().sum::<f64>() / n as f64, worst / t_max)
}

/// The older psid-q layout of `psidpsiq.BATCH` (another 4 pole-pair motor) compiles with
/// nothing in `[tables]` beyond the file and its format: its partial last position (90 deg
/// after a short step of 2.5 deg) is dropped, its no-load point (computed twice, the runs 0.1
/// % apart) averaged, and its torque column passes the identity where its solver torque
/// scatters from position to position. The torque estimate at its operating point
/// id = -100 A, iq = 100 A (a node) is within 1 % of the file's own torque there.
#[test]
fn femag_psidpsiq_run_compiles_as_delivered() {
    let file = femag_fixture("psidpsiq.BATCH");
    let text = femag_spec(
        &file,
        &[
            ("id_a", "[-200.0, 0.0]"),
            ("iq_a", "[0.0, 200.0]"),
            ("torque_nm", "[-20.0, 420.0]"),
        ],
    );
    let (map, notes) = load_spec_text("psidpsiq", &text).unwrap_or_else(|d| panic!("{d}"));
    let all = all_notes(&notes);
    for want in [
        "dropped a partial position from 10 operating points",
        "appears twice",
        "so used their mean (tables.duplicates = \"agreeing\"",
        "standard error of the period mean",
    ] {
        assert!(all.contains(want), "{want}: {all}");
    }
    assert_eq!((map.id.start, map.id.end()), (-200.0, 0.0));
    assert_eq!((map.id.len, map.iq.len, map.theta.len), (3, 3, 15));
    let d = temp_dir("psidpsiq");
    let path = d.join("pmsmc.toml");
    std::fs::write(&path, &text).unwrap();
    let c = pmsmc::compile(&path).unwrap_or_else(|d| panic!("{d}"));
    let _ = std::fs::remove_dir_all(&d);
    let (file_mean, positions) = femag_torque_column_mean(
        &std::fs::read_to_string(&file).unwrap(),
        "Id [A]",
        -100.0,
        1,
    );
    assert_eq!(positions, 15);
    let (mean, worst) = torque_est_against_map(&c, 1, 1, file_mean);
    let e = (mean - file_mean).abs() / file_mean.abs();
    eprintln!(
        "psidpsiq: torque_est at (-100, 100) A: mean {mean:.3} Nm against the file's {file_mean:.3} \
         Nm ({:.3} %); per position within {:.3} % of the largest",
        100.0 * e,
        100.0 * worst
    );
    assert!(e < 0.01, "{mean} against {file_mean}");
    assert!(worst < 0.01, "{worst}");
}

/// The ldq run of another motor from a newer FEMAG release (`ldqlosses-2024b2.BATCH`: 8 pole
/// pairs, one pole simulated, beta from -90 to 90 deg, 23 positions of 1.991 deg mechanical
/// that do not divide the 45 deg period, whose torque at the repeated period end after the
/// short last step differs from the first position's by up to 21 Nm while its flux linkages
/// repeat) compiles with nothing in `[tables]` beyond the file and its format. The controller
/// is the example's with this motor's pole pairs, ranges and gains. The torque estimate at the
/// operating point I = 14.14 A, beta = -45 deg (id = -10 A, iq = 10 A, a corner of the
/// resampled grid) is within 1 % of the file's own mean torque there.
#[test]
fn femag_ldqlosses_run_compiles_as_delivered() {
    let file = femag_fixture("ldqlosses-2024b2.BATCH");
    let text = femag_spec(
        &file,
        &[
            ("pole_pairs", "8"),
            ("id_a", "[-14.0, 14.0]"),
            ("iq_a", "[0.0, 14.0]"),
            ("speed_rpm", "[-400.0, 400.0]"),
            ("torque_nm", "[-20.0, 380.0]"),
            ("kp_a_per_nm", "0.01"),
            ("ki_a_per_nm_s", "600.0"),
            ("kp_d_v_per_a", "30.0"),
            ("kp_q_v_per_a", "30.0"),
            ("ki_d_v_per_a_s", "3000.0"),
            ("ki_q_v_per_a_s", "3000.0"),
        ],
    );
    let (map, notes) = load_spec_text("ldqlosses", &text).unwrap_or_else(|d| panic!("{d}"));
    let all = all_notes(&notes);
    for want in [
        "(\"Fast LD-LQ-Identification\"): 20 operating points",
        "beta convention \"femag\"",
        "the rotor positions are 23 at a step",
        "their torque after the short step differs from the first position's",
        "held-out error",
    ] {
        assert!(all.contains(want), "{want}: {all}");
    }
    assert_eq!((map.id.start, map.id.end()), (-10.0, 10.0));
    assert_eq!((map.iq.start, map.iq.end()), (0.0, 10.0));
    let d = temp_dir("ldqlosses");
    let path = d.join("pmsmc.toml");
    std::fs::write(&path, &text).unwrap();
    let c = pmsmc::compile(&path).unwrap_or_else(|d| panic!("{d}"));
    let _ = std::fs::remove_dir_all(&d);
    let (file_mean, positions) = femag_torque_column_mean(
        &std::fs::read_to_string(&file).unwrap(),
        "Angle I-Up [Degree]",
        -45.0,
        3,
    );
    assert_eq!(positions, 23);
    let (mean, worst) = torque_est_against_map(&c, 0, c.map.iq.len - 1, file_mean);
    let e = (mean - file_mean).abs() / file_mean.abs();
    eprintln!(
        "ldqlosses: torque_est at (-10, 10) A: mean {mean:.3} Nm against the file's \
         {file_mean:.3} Nm ({:.3} %); per position within {:.3} % of the largest",
        100.0 * e,
        100.0 * worst
    );
    assert!(e < 0.01, "{mean} against {file_mean}");
    assert!(worst < 0.01, "{worst}");
}
