//! Property tests of the front ends (proptest): random well-formed tables round-trip through
//! ingest exactly; random malformed tables, specs, FEMAG files and .mat bytes never panic and
//! fail only as input errors. This is also the bounded fuzzing that `.ci/run` runs (raise
//! `PROPTEST_CASES` for a longer run); the cargo-fuzz targets in `fuzz/` go further.

use pmsmc::error::Kind;
use pmsmc::spec::{IngestOptions, TableFormat, TableSource};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The example's table source with another header mapping: id, iq, theta (deg), psi_d,
/// psi_q and optionally torque.
fn source(theta: bool, torque: bool) -> TableSource {
    let spec =
        pmsmc::spec::load(&root().join("examples/pm270l8/pmsmc.toml")).expect("example spec");
    let mut src = spec.tables;
    src.file = PathBuf::from("random.csv");
    src.point_column = None;
    src.columns.id.name = "id".into();
    src.columns.iq.name = "iq".into();
    src.columns.psi_d.name = "psi_d".into();
    src.columns.psi_q.name = "psi_q".into();
    if let Some(t) = src.columns.theta.as_mut() {
        t.name = "theta".into();
    }
    if !theta {
        src.columns.theta = None;
    }
    if let Some(t) = src.columns.torque.as_mut() {
        t.name = "torque".into();
    }
    if !torque {
        src.columns.torque = None;
    }
    src.duplicates = pmsmc::spec::DuplicateRule::Error;
    src
}

/// A random well-formed table: its grid, its values (physically consistent: psi_d rising
/// along id, psi_q along iq, small cross terms) and the CSV text.
#[derive(Debug, Clone)]
struct Table {
    id0: f64,
    hd: f64,
    nd: usize,
    iq0: f64,
    hq: f64,
    nq: usize,
    nt: usize,
    torque: bool,
    /// (a, b, c) -> (psi_d, psi_q, torque)
    vals: Vec<(f64, f64, f64)>,
    /// Operating points in file order.
    order: Vec<(usize, usize)>,
}

impl Table {
    fn csv(&self) -> String {
        let mut s = String::from(if self.torque {
            "id,iq,theta,psi_d,psi_q,torque\n"
        } else {
            "id,iq,theta,psi_d,psi_q\n"
        });
        if self.nt == 1 {
            s = s.replace("theta,", "");
        }
        for &(a, b) in &self.order {
            for c in 0..self.nt {
                let (pd, pq, t) = self.vals[(a * self.nq + b) * self.nt + c];
                let id = self.id0 + self.hd * a as f64;
                let iq = self.iq0 + self.hq * b as f64;
                let th = 360.0 * c as f64 / self.nt as f64;
                let mut row = format!("{id:?},{iq:?},");
                if self.nt > 1 {
                    row.push_str(&format!("{th:?},"));
                }
                row.push_str(&format!("{pd:?},{pq:?}"));
                if self.torque {
                    row.push_str(&format!(",{t:?}"));
                }
                s.push_str(&row);
                s.push('\n');
            }
        }
        s
    }
}

fn table() -> impl Strategy<Value = Table> {
    (
        (-20i32..=0, 1u32..=8, 2usize..=6),
        (-10i32..=10, 1u32..=8, 2usize..=6),
        prop_oneof![Just(1usize), 2usize..=12],
        any::<bool>(),
        any::<u64>(),
    )
        .prop_map(|((d0, dh, nd), (q0, qh, nq), nt, torque, seed)| {
            let (hd, hq) = (2.5 * dh as f64, 2.5 * qh as f64);
            let (id0, iq0) = (5.0 * d0 as f64, 5.0 * q0 as f64);
            // splitmix64 noise in [0, 1).
            let mut state = seed;
            let mut noise = move || {
                state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
            };
            let (sd, sq) = (1e-3 * hd, 2e-3 * hq); // flux steps per node
            let mut vals = Vec::new();
            for a in 0..nd {
                for b in 0..nq {
                    // One torque ripple per operating point with zero mean over the period.
                    for c in 0..nt {
                        let pd = 0.1 + sd * (a as f64 + 0.2 * noise());
                        let pq = sq * (b as f64 + 0.2 * noise());
                        let (id, iq) = (id0 + hd * a as f64, iq0 + hq * b as f64);
                        let t = 6.0 * (pd * iq - pq * id);
                        let _ = c;
                        vals.push((pd, pq, t));
                    }
                }
            }
            let mut order: Vec<(usize, usize)> =
                (0..nd).flat_map(|a| (0..nq).map(move |b| (a, b))).collect();
            // A deterministic shuffle of the operating points.
            for k in (1..order.len()).rev() {
                let j = (noise() * (k + 1) as f64) as usize;
                order.swap(k, j.min(k));
            }
            Table {
                id0,
                hd,
                nd,
                iq0,
                hq,
                nq,
                nt,
                torque,
                vals,
                order,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn well_formed_tables_round_trip_exactly(t in table()) {
        let src = source(t.nt > 1, t.torque);
        let opts = IngestOptions::from_source(&src);
        let text = t.csv();
        let (map, _) = pmsmc::ingest::parse_bytes(&src, &opts, 4, text.as_bytes())
            .map_err(|d| TestCaseError::fail(format!("{d}\n{text}")))?;
        prop_assert_eq!((map.id.len, map.iq.len, map.theta.len), (t.nd, t.nq, t.nt));
        prop_assert!((map.id.start - t.id0).abs() < 1e-9 && (map.id.step - t.hd).abs() < 1e-9);
        prop_assert!((map.iq.start - t.iq0).abs() < 1e-9 && (map.iq.step - t.hq).abs() < 1e-9);
        for a in 0..t.nd {
            for b in 0..t.nq {
                for c in 0..t.nt {
                    let (pd, pq, tq) = t.vals[(a * t.nq + b) * t.nt + c];
                    prop_assert_eq!(map.psi_d.at(a, b, c), pd);
                    prop_assert_eq!(map.psi_q.at(a, b, c), pq);
                    if let Some(g) = &map.torque {
                        prop_assert_eq!(g.at(a, b, c), tq);
                    }
                }
            }
        }
    }
}

/// Mutations of a valid text: replace, insert or delete bytes at random places.
fn mutated(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = base.len().max(1);
    proptest::collection::vec((0..n, 0u8..3, any::<u8>()), 1..12).prop_map(move |edits| {
        let mut b = base.clone();
        for (at, kind, byte) in edits {
            let at = at.min(b.len());
            let pick = [
                b',', b'\n', b'-', b'.', b'e', b'1', b'[', b'{', b'"', b'=', b'#', byte,
            ];
            let c = pick[byte as usize % pick.len()];
            match kind {
                0 if at < b.len() => b[at] = c,
                1 => b.insert(at, c),
                _ if at < b.len() => {
                    b.remove(at);
                }
                _ => {}
            }
        }
        b
    })
}

fn small_csv() -> Vec<u8> {
    let text =
        std::fs::read_to_string(root().join("examples/pm270l8/data/psidq_theta.csv")).unwrap();
    // The header and the first 4 operating points (the no-load run and points 1 to 3).
    let lines: Vec<&str> = text.lines().take(1 + 37 * 4).collect();
    (lines.join("\n") + "\n").into_bytes()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn malformed_csv_never_panics(bytes in mutated(small_csv())) {
        let spec = pmsmc::spec::load(&root().join("examples/pm270l8/pmsmc.toml")).unwrap();
        let opts = IngestOptions::from_source(&spec.tables);
        if let Err(d) = pmsmc::ingest::parse_bytes(&spec.tables, &opts, 4, &bytes) {
            prop_assert_eq!(d.kind, Kind::Input, "{}", d);
            prop_assert!(!d.to_string().contains('\n'));
        }
    }

    #[test]
    fn random_bytes_as_csv_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let spec = pmsmc::spec::load(&root().join("examples/pm270l8/pmsmc.toml")).unwrap();
        let opts = IngestOptions::from_source(&spec.tables);
        if let Err(d) = pmsmc::ingest::parse_bytes(&spec.tables, &opts, 4, &bytes) {
            prop_assert_eq!(d.kind, Kind::Input, "{}", d);
        }
    }

    #[test]
    fn malformed_specs_never_panic(bytes in mutated(spec_text().into_bytes())) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(d) = pmsmc::spec::parse(&text, &root().join("examples/pm270l8/pmsmc.toml")) {
            prop_assert_eq!(d.kind, Kind::Input, "{}", d);
            prop_assert!(!d.to_string().contains('\n'), "{}", d);
        }
    }

    #[test]
    fn malformed_femag_never_panics(bytes in mutated(femag_excerpt())) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = pmsmc::ingest::parse_femag(Path::new("x.BATCH"), &text);
        let spec = pmsmc::spec::load(&root().join("examples/pm270l8/pmsmc-femag.toml")).unwrap();
        let opts = IngestOptions::from_source(&spec.tables);
        if let Err(d) = pmsmc::ingest::parse_bytes(&spec.tables, &opts, 4, &bytes) {
            prop_assert_eq!(d.kind, Kind::Input, "{}", d);
        }
    }

    #[test]
    fn malformed_mat_never_panics(bytes in mutated(mat_bytes())) {
        let mut src = pmsmc::spec::load(&root().join("examples/baldor/pmsmc.toml")).unwrap().tables;
        src.format = TableFormat::Mat;
        src.columns.psi_d.name = "psi_d".into();
        src.columns.psi_q.name = "psi_q".into();
        let opts = IngestOptions::from_source(&src);
        if let Err(d) = pmsmc::ingest::parse_bytes(&src, &opts, 2, &bytes) {
            prop_assert_eq!(d.kind, Kind::Input, "{}", d);
        }
    }
}

fn spec_text() -> String {
    let csv = root().join("examples/pm270l8/data/psidq_theta.csv");
    std::fs::read_to_string(root().join("examples/pm270l8/pmsmc.toml"))
        .unwrap()
        .replace("data/psidq_theta.csv", &csv.display().to_string())
}

fn femag_excerpt() -> Vec<u8> {
    // The machine data, the no-load run and its torque table.
    let text =
        std::fs::read_to_string(root().join("examples/pm270l8/data/psidq-losses.BATCH")).unwrap();
    let lines: Vec<&str> = text.lines().take(400).collect();
    (lines.join("\n") + "\n").into_bytes()
}

fn mat_bytes() -> Vec<u8> {
    std::fs::read(root().join("compiler/tests/fixtures/formats/baldor_grid.mat")).unwrap()
}
