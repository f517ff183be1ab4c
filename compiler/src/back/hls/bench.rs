//! The C-simulation testbench and the Vitis HLS script of the HLS folder.
//!
//! Owns: `tb_<prefix>.cpp` (replays the golden vectors and the closed-loop trace, fails on
//! any bit difference, prints one pass/fail line) and `run_hls.tcl` (csim, csynth, cosim,
//! export, with the part and clock of `[hls]`). Must not: compute the expected values (the
//! vector files hold the interpreter's; [`crate::vectors`] writes them).

use std::fmt::Write;

use super::writer::{comment, Field, Writer};
use crate::spec::HlsSetting;
use crate::vectors::harness::names;
use crate::vectors::Kind;

/// The records co-simulation replays of each file (RTL simulation is slow).
pub const COSIM_RECORDS: usize = 200;

fn loads(o: &mut String, fun: &str, ty: &str, fields: &[Field]) {
    let _ = writeln!(o, "void {fun}({ty} &x, const long long *v)\n{{");
    if fields.is_empty() {
        let _ = writeln!(o, "    (void)x;\n    (void)v;");
    }
    for (k, f) in fields.iter().enumerate() {
        let _ = writeln!(o, "    x.{} = {}(v[{k}]);", f.name, f.ty);
    }
    let _ = writeln!(o, "}}\n");
}

fn checks(o: &mut String, fun: &str, ty: &str, fields: &[Field]) {
    let _ = writeln!(
        o,
        "// The fields of `x` that differ from `v` (each reported), counted.\nint {fun}(const char *file, long rec, const char *what, const {ty} &x, const long long *v)\n{{\n    int bad = 0;"
    );
    if fields.is_empty() {
        let _ = writeln!(
            o,
            "    (void)file;\n    (void)rec;\n    (void)what;\n    (void)x;\n    (void)v;"
        );
    }
    for (k, f) in fields.iter().enumerate() {
        let get = if f.signed {
            format!("x.{}.to_int64()", f.name)
        } else {
            format!("(long long)x.{}.to_uint64()", f.name)
        };
        let _ = writeln!(
            o,
            "    if ({get} != v[{k}]) {{\n        differ(file, rec, what, \"{}\", v[{k}], {get});\n        bad++;\n    }}",
            f.name
        );
    }
    let _ = writeln!(o, "    return bad;\n}}\n");
}

/// `tb_<prefix>.cpp`.
pub(super) fn testbench(w: &Writer, header_name: &str, file: &str) -> String {
    let p = w.b.p;
    let pf = &w.b.pf;
    let (inputs, outputs, states) = w.fields();
    let random = names(p, Kind::Random).data;
    let trace = names(p, Kind::Trace).data;
    let mut o = w.banner(file, "the C-simulation testbench");
    o.push_str("\n//\n");
    o.push_str(&comment(
        &format!(
            "Replays the golden vectors of {random} (independent steps: the state before, the inputs) through {pf}_step, and the closed-loop trace of {trace} from the reset through {pf}_top (the state in its registers) and through {pf}_step (the state carried here); every output and every next state must equal the interpreter's, bit for bit. Build and run from this folder (the ap_types headers of Vitis HLS or of the hls4ml package):\n    g++ -std=c++14 -I. -I<ap_types> *.cpp -o tb && ./tb\nIt prints one line, PASS or FAIL (the first differences go to stderr), and exits with 0 or 1. An argument N replays only the first N records of each file (co-simulation)."
        ),
        "",
    ));
    o.push_str("\n#include <cstdio>\n#include <cstdlib>\n#include <cstring>\n");
    let _ = writeln!(o, "#include \"{header_name}\"\n\nnamespace {{\n");
    let _ = writeln!(
        o,
        "const int N_STATES = {};\nconst int N_INPUTS = {};\nconst int N_OUTPUTS = {};\nconst int N_VALUES = 2 * N_STATES + N_INPUTS + N_OUTPUTS;\n// the most differences printed in detail\nconst long SHOWN = 10;\nlong shown = 0;\n",
        states.len(),
        inputs.len(),
        outputs.len()
    );
    o.push_str(
        "void differ(const char *file, long rec, const char *what, const char *field, long long want, long long got)\n{\n    if (shown < SHOWN) {\n        std::fprintf(stderr, \"%s: record %ld: %s %s: expected %lld, got %lld\\n\", file, rec, what, field, want, got);\n    }\n    shown++;\n}\n\n",
    );
    loads(&mut o, "load_state", &format!("{pf}_state_t"), &states);
    loads(&mut o, "load_inputs", &format!("{pf}_inputs_t"), &inputs);
    checks(&mut o, "check_state", &format!("{pf}_state_t"), &states);
    checks(
        &mut o,
        "check_outputs",
        &format!("{pf}_outputs_t"),
        &outputs,
    );
    let _ = write!(
        o,
        r#"// The next line of `f` (a longer one is cut, its rest skipped); false at the end.
bool next_line(std::FILE *f, char *buf, int n)
{{
    if (std::fgets(buf, n, f) == NULL) {{
        return false;
    }}
    const std::size_t len = std::strlen(buf);
    if (len > 0 && buf[len - 1] != '\n') {{
        int c;
        do {{
            c = std::fgetc(f);
        }} while (c != EOF && c != '\n');
    }}
    return true;
}}

// Replays the vectors of `path` (at most `limit` records when limit >= 0). Returns the
// records that differ, or -1 (with a message in `why`) when the file is missing or malformed;
// `count` gets the records replayed.
long replay(const char *path, bool want_trace, long limit, long &count, char *why, int why_len)
{{
    std::FILE *f = std::fopen(path, "r");
    if (f == NULL) {{
        std::snprintf(why, why_len, "cannot open %s (run from the folder that holds it)", path);
        return -1;
    }}
    char line[4096];
    char kind[16] = "";
    int version = 0, ns = -1, ni = -1, no = -1;
    long n = -1;
    do {{
        if (!next_line(f, line, (int)sizeof line)) {{
            std::snprintf(why, why_len, "%s has no pmsmc-vectors header line", path);
            std::fclose(f);
            return -1;
        }}
    }} while (line[0] == '#');
    if (std::sscanf(line, "pmsmc-vectors %d %15s %d %d %d %ld", &version, kind, &ns, &ni, &no, &n) != 6
        || version != 1 || n < 0 || std::strcmp(kind, want_trace ? "trace" : "random") != 0) {{
        std::snprintf(why, why_len, "%s is not a golden-vector file of format 1 with %s records", path,
                      want_trace ? "trace" : "random");
        std::fclose(f);
        return -1;
    }}
    if (ns != N_STATES || ni != N_INPUTS || no != N_OUTPUTS) {{
        std::snprintf(why, why_len, "%s has %d states, %d inputs, %d outputs; the program has %d, %d, %d", path,
                      ns, ni, no, N_STATES, N_INPUTS, N_OUTPUTS);
        std::fclose(f);
        return -1;
    }}
    if (limit >= 0 && limit < n) {{
        n = limit;
    }}
    long failed = 0;
    long long v[N_VALUES + 1];
    {pf}_state_t carried;
    {pf}_reset(carried);
    for (long rec = 0; rec < n; rec++) {{
        for (int j = 0; j < N_VALUES; j++) {{
            if (std::fscanf(f, "%lld", &v[j]) != 1) {{
                std::snprintf(why, why_len, "%s: record %ld is incomplete", path, rec);
                std::fclose(f);
                return -1;
            }}
        }}
        const long long *vs = v;
        const long long *vi = v + N_STATES;
        const long long *vo = vi + N_INPUTS;
        const long long *vn = vo + N_OUTPUTS;
        {pf}_inputs_t in;
        load_inputs(in, vi);
        {pf}_outputs_t out;
        {pf}_state_t next;
        int bad = 0;
        if (want_trace) {{
            bad += check_state(path, rec, "state before the step (carried from the reset)", carried, vs);
            {pf}_outputs_t top_out;
            {pf}_top(in, top_out, rec == 0);
            bad += check_outputs(path, rec, "output of {pf}_top", top_out, vo);
            {pf}_step(in, carried, out, next);
            carried = next;
        }} else {{
            {pf}_state_t s;
            load_state(s, vs);
            {pf}_step(in, s, out, next);
        }}
        bad += check_outputs(path, rec, "output", out, vo);
        bad += check_state(path, rec, "next state", next, vn);
        if (bad != 0) {{
            failed++;
        }}
    }}
    std::fclose(f);
    count = n;
    return failed;
}}

}} // namespace

int main(int argc, char **argv)
{{
    const long limit = argc > 1 ? std::strtol(argv[1], NULL, 10) : -1;
    char why[512] = "";
    long nv = 0, nt = 0;
    const long bv = replay("{random}", false, limit, nv, why, (int)sizeof why);
    if (bv < 0) {{
        std::printf("FAIL {pf}: %s\n", why);
        return 1;
    }}
    const long bt = replay("{trace}", true, limit, nt, why, (int)sizeof why);
    if (bt < 0) {{
        std::printf("FAIL {pf}: %s\n", why);
        return 1;
    }}
    if (bv != 0 || bt != 0) {{
        std::printf("FAIL {pf}: %ld of %ld random vectors and %ld of %ld trace steps differ from the interpreter\n", bv, nv,
                    bt, nt);
        return 1;
    }}
    std::printf("PASS {pf}: %ld random vectors and %ld closed-loop trace steps bit-exact (outputs and next state; the trace through {pf}_top and {pf}_step)\n",
                nv, nt);
    return 0;
}}
"#
    );
    o
}

/// `run_hls.tcl`.
pub(super) fn tcl(w: &Writer, source: &str, testbench: &str) -> String {
    let p = w.b.p;
    let h = &w.hls;
    let pf = &w.b.pf;
    let top = match h.setting {
        HlsSetting::Throughput => format!("{pf}_step"),
        HlsSetting::Area => format!("{pf}_top"),
    };
    let solution = match h.setting {
        HlsSetting::Throughput => "throughput",
        HlsSetting::Area => "area",
    };
    let mut o = String::new();
    for l in w.banner("run_hls.tcl", "the Vitis HLS flow").lines() {
        let _ = writeln!(o, "#{}", l.trim_start_matches("//"));
    }
    let _ = writeln!(
        o,
        "#\n# C simulation (the testbench against the golden vectors), synthesis, co-simulation of the\n# RTL on the first {COSIM_RECORDS} records of each vector file, and export as an IP. From this folder:\n#     vitis_hls -f run_hls.tcl\n# The top is {top} ({}).\n",
        super::writer::setting_text(h)
    );
    let _ = writeln!(o, "open_project -reset {pf}_hls");
    let _ = writeln!(o, "set_top {top}");
    let _ = writeln!(o, "add_files {source} -cflags \"-std=c++14\"");
    let _ = writeln!(o, "add_files -tb {testbench} -cflags \"-std=c++14\"");
    let _ = writeln!(o, "add_files -tb {}", names(p, Kind::Random).data);
    let _ = writeln!(o, "add_files -tb {}", names(p, Kind::Trace).data);
    let _ = writeln!(o, "open_solution -reset {solution}");
    let _ = writeln!(o, "set_part {{{}}}", h.part);
    let _ = writeln!(
        o,
        "create_clock -period {:.3} -name default",
        1e3 / h.clock_mhz
    );
    let _ = writeln!(o, "csim_design");
    let _ = writeln!(o, "csynth_design");
    let _ = writeln!(o, "cosim_design -argv {{{COSIM_RECORDS}}}");
    let _ = writeln!(o, "export_design -format ip_catalog");
    let _ = writeln!(o, "exit");
    o
}
