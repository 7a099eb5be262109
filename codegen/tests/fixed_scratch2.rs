//! scratch: the lead's programs
use codegen::fixed::{compile, CompileOptions};
#[test]
fn lead_programs() {
    let spec = model_spec::Spec::bundled().unwrap();
    let report = design::design(&spec);
    let fw = codegen::firmware::firmware(&spec, &report).unwrap();
    for p in &fw.programs {
        let t = std::time::Instant::now();
        match compile(p, &CompileOptions::default()) {
            Ok(m) => {
                println!("== {} ({:?}) pieces {}", p.name, t.elapsed(), m.pieces());
                for o in m.outputs() { println!("  out {} {} range {} err {:.3e} arith {:.3e} steady {:?}", o.name, o.format, o.range, o.error_bound, o.arithmetic_error_bound, o.steady_error_bound); }
                for s in m.states() { println!("  state {} {} upd {:?} traj {:?}", s.name, s.format, s.update_error, s.trajectory); }
                for t in m.tables() { println!("  table {} {} entries shift {} err {:.3e}", t.name, t.entries.len(), t.shift, t.max_error); }
                println!("  {:?}", m.op_counts());
            }
            Err(e) => println!("== {} FAILED: {e}", p.name),
        }
    }
}
#[test]
fn kalman_detail() {
    let spec = model_spec::Spec::bundled().unwrap();
    let report = design::design(&spec);
    let fw = codegen::firmware::firmware(&spec, &report).unwrap();
    let p = fw.programs.iter().find(|p| p.name == "kalman").unwrap();
    let m = compile(p, &CompileOptions::default()).unwrap();
    for b in m.bindings() { println!("{} {} {} {:.3e} {:.3e}", b.name, b.format, b.range, b.error_bound, b.arithmetic_error_bound); }
    println!("{}", m.source());
}
