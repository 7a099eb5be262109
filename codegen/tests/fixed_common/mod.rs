//! Shared support for the fixed-point compiler tests: the test programs, a seeded RNG, and
//! the sweep that measures the interpreter against `Program::eval`.
#![allow(dead_code)]

use codegen::fixed::{CompileOptions, CompiledModule, compile};
use codegen::program::{
    Binding, InputKind, InputSignal, Output, Program, StateUpdate, StateVariable,
};
use model_spec::expr::Expr;
use model_spec::interval::Interval;

/// A deterministic SplitMix64 generator.
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi]`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in `lo..=hi`.
    pub fn integer(&mut self, lo: i64, hi: i64) -> i64 {
        let span = (hi - lo + 1) as u64;
        lo + (self.next_u64() % span) as i64
    }
}

pub fn interval(lo: f64, hi: f64) -> Interval {
    match Interval::new(lo, hi) {
        Some(range) => range,
        None => panic!("bad interval [{lo}, {hi}]"),
    }
}

pub fn parse(text: &str) -> Expr {
    match text.parse() {
        Ok(expr) => expr,
        Err(error) => panic!("`{text}`: {error}"),
    }
}

pub fn quantity(name: &str, lo: f64, hi: f64) -> InputSignal {
    InputSignal {
        name: name.into(),
        range: interval(lo, hi),
        kind: InputKind::Quantity,
        unit: "1".into(),
        doc: format!("test input {name}"),
    }
}

pub fn raw(name: &str, lo: f64, hi: f64, bits: u32, unsigned: bool) -> InputSignal {
    InputSignal {
        name: name.into(),
        range: interval(lo, hi),
        kind: InputKind::RawCode { bits, unsigned },
        unit: "count".into(),
        doc: format!("test raw code {name}"),
    }
}

pub fn state(name: &str, lo: f64, hi: f64, initial: f64, bits: u32) -> StateVariable {
    StateVariable {
        name: name.into(),
        range: interval(lo, hi),
        initial,
        bits,
        unit: "1".into(),
        doc: format!("test state {name}"),
    }
}

pub fn binding(name: &str, text: &str) -> Binding {
    Binding {
        name: name.into(),
        expr: parse(text),
        unit: "1".into(),
        doc: format!("test binding {name}"),
    }
}

pub fn output(name: &str, text: &str) -> Output {
    Output {
        name: name.into(),
        expr: parse(text),
        unit: "1".into(),
        doc: format!("test output {name}"),
    }
}

pub fn update(state: &str, text: &str) -> StateUpdate {
    StateUpdate {
        state: state.into(),
        expr: parse(text),
    }
}

pub fn program(name: &str, inputs: Vec<InputSignal>, outputs: Vec<Output>) -> Program {
    Program {
        name: name.into(),
        doc: format!("Test program {name}."),
        origin: format!("tests.{name}"),
        constants: Vec::new(),
        inputs,
        states: Vec::new(),
        bindings: Vec::new(),
        outputs,
        updates: Vec::new(),
        splits: Vec::new(),
    }
}

/// One test program and what is asserted about it.
pub struct Case {
    pub program: Program,
    /// Linear (or piecewise linear) law: the bound must be within 4× of the observed error.
    pub linear: bool,
}

/// The pole-placement-like 4-term linear feedback `u = −Σ kᵢxᵢ`.
pub fn linear_feedback() -> Program {
    program(
        "linear_feedback",
        vec![
            quantity("theta", -0.6, 0.6),
            quantity("theta_dot", -6.0, 6.0),
            quantity("x", -5.0, 5.0),
            quantity("x_dot", -2.0, 2.0),
        ],
        vec![output(
            "u",
            "-(-6.68 * theta + -0.747 * theta_dot + -0.304 * x + -0.426 * x_dot)",
        )],
    )
}

/// A PD law saturated to ±2.5.
pub fn clamped_pd() -> Program {
    program(
        "clamped_pd",
        vec![quantity("e", -1.0, 1.0), quantity("e_dot", -10.0, 10.0)],
        vec![output("u", "clamp(12.5 * e + 0.8 * e_dot, -2.5, 2.5)")],
    )
}

/// A PI law whose integrator is clamped to its range (anti-windup).
pub fn integrator() -> Program {
    let mut p = program(
        "integrator",
        vec![quantity("e", -0.5, 0.5)],
        vec![output("u", "3 * e + 0.9 * i")],
    );
    p.states = vec![state("i", -1.0, 1.0, 0.0, 32)];
    p.bindings = vec![binding("i_next", "i + 0.01 * e")];
    p.updates = vec![update("i", "i_next")];
    p
}

/// A product chain with tables: `sin θ · cos θ · θ̇²`.
pub fn product_chain() -> Program {
    let mut p = program(
        "product_chain",
        vec![
            quantity("theta", -0.6, 0.6),
            quantity("theta_dot", -6.0, 6.0),
        ],
        vec![output("y", "sin(theta) * cos(theta) * theta_dot^2")],
    );
    p.splits = vec![("theta".into(), 8)];
    p
}

/// Cart-pole-like pitch acceleration: a quotient with a denominator bounded away from 0.
pub fn division() -> Program {
    let mut p = program(
        "division",
        vec![
            quantity("theta", -0.6, 0.6),
            quantity("theta_dot", -6.0, 6.0),
            quantity("tau", -3.0, 3.0),
        ],
        vec![output(
            "theta_ddot",
            "(9.81 * sin(theta) - cos(theta) * (tau + 0.3 * theta_dot^2 * sin(theta))) / (0.75 * cos(theta)^2 * 0.3 - 1)",
        )],
    );
    p.splits = vec![("theta".into(), 8)];
    p
}

/// Accelerometer tilt: `atan2(ax, az)` over ±2 g.
pub fn tilt() -> Program {
    program(
        "tilt",
        vec![quantity("ax", -19.6, 19.6), quantity("az", -19.6, 19.6)],
        vec![output("angle", "atan2(ax, az)")],
    )
}

/// A 2-state Kalman-like angle/rate estimator with constant gains.
pub fn kalman2() -> Program {
    let mut p = program(
        "kalman2",
        vec![quantity("phi", -1.0, 1.0), quantity("omega", -8.0, 8.0)],
        vec![output("theta", "theta_new"), output("rate", "rate_new")],
    );
    p.states = vec![
        state("th", -1.0, 1.0, 0.0, 32),
        state("w", -8.0, 8.0, 0.0, 32),
    ];
    p.bindings = vec![
        binding("pred", "th + 0.01 * w"),
        binding("innovation", "phi - pred"),
        binding("theta_new", "pred + 0.6 * innovation"),
        binding("rate_new", "w + 0.5 * (omega - w) + 5 * innovation"),
    ];
    p.updates = vec![update("th", "theta_new"), update("w", "rate_new")];
    p
}

/// Every test program.
pub fn cases() -> Vec<Case> {
    vec![
        Case {
            program: linear_feedback(),
            linear: true,
        },
        Case {
            program: clamped_pd(),
            linear: true,
        },
        Case {
            program: integrator(),
            linear: true,
        },
        Case {
            program: product_chain(),
            linear: false,
        },
        Case {
            program: division(),
            linear: false,
        },
        Case {
            program: tilt(),
            linear: false,
        },
        Case {
            program: kalman2(),
            linear: true,
        },
    ]
}

pub fn compiled(program: &Program) -> CompiledModule {
    match compile(program, &CompileOptions::default()) {
        Ok(module) => module,
        Err(error) => panic!("{error}"),
    }
}

/// Observed worst errors of one module over a sweep.
#[derive(Debug, Default)]
pub struct Observed {
    /// Per output: worst |fixed − law(real inputs)|.
    pub outputs: Vec<f64>,
    /// Per output: worst |fixed − law(quantized inputs)|.
    pub arithmetic: Vec<f64>,
    /// Per state: worst one-step |next held − law's next|.
    pub states: Vec<f64>,
    /// Points evaluated.
    pub points: usize,
}

/// `|fixed − law|`, crediting the f64 law with a relative 1e-12 for its own rounding: the
/// compiler's bounds are against the exact real law, which `Program::eval` computes in f64.
pub fn deviation(fixed: f64, law: f64) -> f64 {
    ((fixed - law).abs() - 1e-12 * (1.0 + law.abs())).max(0.0)
}

/// One point of the box: real inputs and raw states.
#[derive(Clone, Debug)]
struct Point {
    inputs: Vec<f64>,
    states: Vec<i32>,
}

/// One point: records its errors in `observed` and returns, per output, its error against
/// the law at the real inputs.
fn evaluate_point(module: &CompiledModule, point: &Point, observed: &mut Observed) -> Vec<f64> {
    let (real_inputs, raw_states) = (&point.inputs, &point.states);
    let program = module.program();
    let raw_inputs: Vec<i32> = real_inputs
        .iter()
        .enumerate()
        .map(|(i, &x)| module.quantize_input(i, x))
        .collect();
    let quantized: Vec<f64> = raw_inputs
        .iter()
        .enumerate()
        .map(|(i, &r)| module.input_to_real(i, r))
        .collect();
    let states: Vec<f64> = raw_states
        .iter()
        .enumerate()
        .map(|(j, &r)| module.state_to_real(j, r))
        .collect();
    let mut next = raw_states.to_vec();
    let outputs = module.run(&mut next, &raw_inputs);
    let law = match program.eval(real_inputs, &states) {
        Ok(law) => law,
        Err(error) => panic!("{}: {error}", program.name),
    };
    let law_quantized = match program.eval(&quantized, &states) {
        Ok(law) => law,
        Err(error) => panic!("{}: {error}", program.name),
    };
    let mut errors = Vec::with_capacity(outputs.len());
    for (k, &raw) in outputs.iter().enumerate() {
        let fixed = module.to_real(k, raw);
        let error = deviation(fixed, law.outputs[k]);
        errors.push(error);
        observed.outputs[k] = observed.outputs[k].max(error);
        observed.arithmetic[k] =
            observed.arithmetic[k].max(deviation(fixed, law_quantized.outputs[k]));
    }
    for (j, &raw) in next.iter().enumerate() {
        let held = module.state_to_real(j, raw);
        observed.states[j] = observed.states[j].max(deviation(held, law.next_states[j]));
    }
    observed.points += 1;
    errors
}

/// A uniform random point; with `pin = Some(d)`, coordinate `d` sits on a face of the box.
fn random_point(module: &CompiledModule, rng: &mut Rng, pin: Option<usize>) -> Point {
    let program = module.program();
    let mut point = Point {
        inputs: program
            .inputs
            .iter()
            .map(|input| match input.kind {
                InputKind::Quantity => rng.uniform(input.range.lo, input.range.hi),
                InputKind::RawCode { .. } => {
                    rng.integer(input.range.lo.ceil() as i64, input.range.hi.floor() as i64) as f64
                }
            })
            .collect(),
        states: module
            .states()
            .iter()
            .map(|s| rng.integer(i64::from(s.raw_min), i64::from(s.raw_max)) as i32)
            .collect(),
    };
    if let Some(d) = pin {
        let high = rng.next_u64() & 1 == 1;
        if let Some(input) = program.inputs.get(d) {
            point.inputs[d] = if high { input.range.hi } else { input.range.lo };
        } else if let Some(state) = module.states().get(d - program.inputs.len()) {
            point.states[d - program.inputs.len()] =
                if high { state.raw_max } else { state.raw_min };
        }
    }
    point
}

/// `point` with one coordinate moved by a random step of 2^-4 … 2^-24 of its range (at
/// least one raw step), kept inside the box.
fn neighbour(module: &CompiledModule, rng: &mut Rng, point: &Point) -> Point {
    let program = module.program();
    let dims = program.inputs.len() + program.states.len();
    let d = rng.integer(0, dims as i64 - 1) as usize;
    let scale = (-(rng.integer(4, 24) as f64)).exp2();
    let sign = if rng.next_u64() & 1 == 1 { 1.0 } else { -1.0 };
    let mut moved = point.clone();
    if let Some(input) = program.inputs.get(d) {
        let width = input.range.hi - input.range.lo;
        let value = match input.kind {
            InputKind::Quantity => point.inputs[d] + sign * scale * width,
            InputKind::RawCode { .. } => point.inputs[d] + sign * (scale * width).round().max(1.0),
        };
        moved.inputs[d] = value.clamp(input.range.lo, input.range.hi);
    } else if let Some(state) = module.states().get(d - program.inputs.len()) {
        let j = d - program.inputs.len();
        let width = f64::from(state.raw_max) - f64::from(state.raw_min);
        let step = (scale * width).round().max(1.0) * sign;
        moved.states[j] = (f64::from(point.states[j]) + step)
            .clamp(f64::from(state.raw_min), f64::from(state.raw_max))
            as i32;
    }
    moved
}

/// Raw grids up to this many points are always swept whole: a pair of 10-bit ADC codes.
const EXHAUSTIVE_POINTS: usize = 1 << 20;

/// The raw grid sizes of a stateless module's inputs, when the whole grid has at most
/// `budget` points.
fn small_grid(module: &CompiledModule, budget: usize) -> Option<Vec<u64>> {
    if !module.states().is_empty() {
        return None;
    }
    let grid: Vec<u64> = module
        .inputs()
        .iter()
        .map(|info| (info.raw_max - info.raw_min + 1).max(1) as u64)
        .collect();
    let mut total: u64 = 1;
    for &n in &grid {
        total = total.checked_mul(n)?;
    }
    (total <= budget as u64).then_some(grid)
}

/// Every corner of the input × state box; then, for a stateless module whose raw input
/// grid fits in `samples` points, the whole grid (exhaustive), and the rest of the budget
/// as below; otherwise `samples` uniform random points, one in eight of
/// them on a face of the box; then `samples / 2` steps of a local search that climbs from
/// the worst points found per output, since the worst rounding alignments are isolated
/// points that uniform sampling rarely hits.
pub fn sweep(module: &CompiledModule, samples: usize, seed: u64) -> Observed {
    let program = module.program();
    let mut observed = Observed {
        outputs: vec![0.0; program.outputs.len()],
        arithmetic: vec![0.0; program.outputs.len()],
        states: vec![0.0; program.states.len()],
        points: 0,
    };
    let dims = program.inputs.len() + program.states.len();
    // Per output, the worst points so far (error, point), at most POOL of them.
    const POOL: usize = 8;
    let mut pools: Vec<Vec<(f64, Point)>> = vec![Vec::new(); program.outputs.len()];
    let record = |pools: &mut Vec<Vec<(f64, Point)>>, errors: &[f64], point: &Point| {
        for (pool, &error) in pools.iter_mut().zip(errors) {
            if pool.len() < POOL || error > pool[POOL - 1].0 {
                pool.push((error, point.clone()));
                pool.sort_by(|a, b| b.0.total_cmp(&a.0));
                pool.truncate(POOL);
            }
        }
    };
    for corner in 0..(1u64 << dims) {
        let bit = |d: usize| corner >> d & 1 == 1;
        let point = Point {
            inputs: program
                .inputs
                .iter()
                .enumerate()
                .map(|(i, input)| {
                    if bit(i) {
                        input.range.hi
                    } else {
                        input.range.lo
                    }
                })
                .collect(),
            states: module
                .states()
                .iter()
                .enumerate()
                .map(|(j, s)| {
                    if bit(program.inputs.len() + j) {
                        s.raw_max
                    } else {
                        s.raw_min
                    }
                })
                .collect(),
        };
        let errors = evaluate_point(module, &point, &mut observed);
        record(&mut pools, &errors, &point);
    }
    let mut rng = Rng::new(seed);
    let mut samples = samples;
    if let Some(grid) = small_grid(module, samples.max(EXHAUSTIVE_POINTS)) {
        // The whole raw grid fits the budget: every raw point once, each quantity input at
        // a random offset within its quantization cell (so input rounding is exercised).
        for cell in 0..grid.iter().product::<u64>() {
            let mut rest = cell;
            let mut point = Point {
                inputs: Vec::with_capacity(grid.len()),
                states: Vec::new(),
            };
            for (i, (info, input)) in module.inputs().iter().zip(&program.inputs).enumerate() {
                let raw = info.raw_min + (rest % grid[i]) as i64;
                rest /= grid[i];
                let centre = module.input_to_real(i, raw as i32);
                point.inputs.push(match input.kind {
                    InputKind::Quantity => (centre + rng.uniform(-0.5, 0.5) * info.format.lsb())
                        .clamp(input.range.lo, input.range.hi),
                    InputKind::RawCode { .. } => centre,
                });
            }
            let errors = evaluate_point(module, &point, &mut observed);
            record(&mut pools, &errors, &point);
        }
        // What is left of the budget goes to random points and the search.
        samples = samples.saturating_sub(grid.iter().product::<u64>() as usize);
    }
    for n in 0..samples {
        let pin = (n % 8 == 7 && dims > 0).then(|| rng.integer(0, dims as i64 - 1) as usize);
        let point = random_point(module, &mut rng, pin);
        let errors = evaluate_point(module, &point, &mut observed);
        record(&mut pools, &errors, &point);
    }
    if dims > 0 {
        for n in 0..samples / 2 {
            let k = n % pools.len().max(1);
            let Some(pool) = pools.get(k) else { break };
            if pool.is_empty() {
                continue;
            }
            let slot = rng.integer(0, pool.len() as i64 - 1) as usize;
            let (error, start) = pool[slot].clone();
            let point = neighbour(module, &mut rng, &start);
            let errors = evaluate_point(module, &point, &mut observed);
            if errors[k] > error {
                pools[k][slot] = (errors[k], point.clone());
            }
            record(&mut pools, &errors, &point);
        }
    }
    observed
}

/// Every corner of `within` (one interval per input, then one per state, real units, each
/// inside [`CompiledModule::analysis_box`]) and `samples` uniform random points of it: the
/// same measurement as [`sweep`] on a smaller box, for the bounds re-derived on it
/// ([`CompiledModule::local_error_bounds`]).
pub fn sweep_within(
    module: &CompiledModule,
    within: &[Interval],
    samples: usize,
    seed: u64,
) -> Observed {
    let program = module.program();
    let inputs = program.inputs.len();
    let mut observed = Observed {
        outputs: vec![0.0; program.outputs.len()],
        arithmetic: vec![0.0; program.outputs.len()],
        states: vec![0.0; program.states.len()],
        points: 0,
    };
    // A state's interval as raw integers it may hold.
    let raw_state = |j: usize, real: f64, up: bool| {
        let state = &module.states()[j];
        let raw = real * state.format.lsb().recip();
        let raw = if up { raw.floor() } else { raw.ceil() };
        (raw as i64).clamp(i64::from(state.raw_min), i64::from(state.raw_max))
    };
    let input_at = |i: usize, t: f64| {
        let (range, declared) = (within[i], program.inputs[i].range);
        let x = range.lo + (range.hi - range.lo) * t;
        match program.inputs[i].kind {
            InputKind::Quantity => x.clamp(declared.lo, declared.hi),
            InputKind::RawCode { .. } => x
                .round()
                .clamp(range.lo.ceil(), range.hi.floor())
                .clamp(declared.lo, declared.hi),
        }
    };
    let state_at = |j: usize, t: f64| {
        let range = within[inputs + j];
        let (lo, hi) = (raw_state(j, range.lo, false), raw_state(j, range.hi, true));
        (lo + ((hi - lo) as f64 * t).round() as i64) as i32
    };
    let dims = within.len();
    let corners = if dims <= 16 { 1u64 << dims } else { 0 };
    for corner in 0..corners {
        let t = |d: usize| (corner >> d & 1) as f64;
        let point = Point {
            inputs: (0..inputs).map(|i| input_at(i, t(i))).collect(),
            states: (0..program.states.len())
                .map(|j| state_at(j, t(inputs + j)))
                .collect(),
        };
        evaluate_point(module, &point, &mut observed);
    }
    let mut rng = Rng::new(seed);
    for _ in 0..samples {
        let point = Point {
            inputs: (0..inputs).map(|i| input_at(i, rng.unit())).collect(),
            states: (0..program.states.len())
                .map(|j| state_at(j, rng.unit()))
                .collect(),
        };
        evaluate_point(module, &point, &mut observed);
    }
    observed
}
