//! `flocktune._flocktune`: the flocktune library as a Python extension
//! module (PyO3), the layer under the `flocktune` package.
//!
//! Thin by design: a call's keyword arguments are the command line's
//! options (`agents=45` is `--agents 45`, `braking_check=True` is
//! `--braking-check`), parsed by the same argument groups
//! ([`flocktune::options`]) into the same run ([`build_spec`]), run by
//! the same library function ([`run_observed`]). So a call and the
//! command given the same options run the same run, bit for bit, and
//! every error is the library's, raised as a `flocktune.Error`.

use flocktune::input::GainSource;
use flocktune::metrics::StepMetrics;
use flocktune::options::args::RunArgs;
use flocktune::options::spec::build_spec;
use flocktune::options::{args, NoteLevel, OptionsError as Refused};
use flocktune::run::{run_observed, Observer, Trajectory};
use flocktune::sim::{NoRemote, Simulation};
use flocktune_shared::Gains;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyException, PyRuntimeError, PyTypeError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::Duration;

pyo3::create_exception!(
    flocktune,
    Error,
    PyException,
    "A flocktune error: what the library refused, and why."
);
pyo3::create_exception!(
    flocktune,
    OptionsError,
    Error,
    "The options ask for no run: an unknown or malformed value, or values that contradict each other."
);
pyo3::create_exception!(
    flocktune,
    InputError,
    Error,
    "A scenario, gains or start-positions file could not be used."
);
pyo3::create_exception!(flocktune, RunError, Error, "The run could not be carried out.");
pyo3::create_exception!(
    flocktune,
    OutputError,
    Error,
    "An output was refused (an input, a secret key, a file of another kind) or could not be written."
);

/// The options of `simulate` as the command line parses them.
#[derive(clap::Parser)]
#[command(name = "simulate", no_binary_name = true, disable_help_flag = true)]
struct SimulateOptions {
    #[command(flatten)]
    run: RunArgs,
    /// Keep every K-th step (and the last) [default: 1].
    #[arg(long, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_RECORD_EVERY)))]
    record_every: Option<u32>,
}

/// The message of `e` and its causes, as the command line prints them on one line.
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text += &format!(": {s}");
        source = s.source();
    }
    text
}

/// `e` as the Python exception of its class.
fn options_error(e: &Refused) -> PyErr {
    match e {
        Refused::Input(_) => InputError::new_err(chain(e)),
        Refused::Threads(_) => RunError::new_err(chain(e)),
        _ => OptionsError::new_err(chain(e)),
    }
}

/// The command-line words of `options` (keyword arguments), one word per
/// option, `--key=value` (underscores as hyphens), so that no value is
/// read as a flag; a flag's `True` is `--key` alone, `False` and `None`
/// nothing. Numbers are written as Rust writes them (the shortest text
/// that reads back as the same value): ints and anything with
/// `__index__` (numpy's integers) as integers, other numbers (numpy's
/// floats) through `float()`; numpy's bool as a bool; paths through
/// `os.fspath`. An unknown keyword, a flag given anything but a bool, or
/// an option given a bool, is a `TypeError` naming the keyword.
fn words(options: Option<&Bound<'_, PyDict>>, command: &clap::Command) -> PyResult<Vec<String>> {
    let mut words = Vec::new();
    let Some(options) = options else { return Ok(words) };
    let py = options.py();
    let fspath = py.import("os")?.getattr("fspath")?;
    let index = py.import("operator")?.getattr("index")?;
    let numpy_bool = py.import("numpy").and_then(|np| np.getattr("bool_")).ok();
    for (key, value) in options.iter() {
        let key: String = key.extract()?;
        if key == "gains"
            && value.is_instance_of::<PyDict>()
            && command.get_arguments().any(|a| a.get_long() == Some("gains"))
        {
            continue;
        }
        let arg = command
            .get_arguments()
            .find(|a| a.get_long().is_some_and(|long| long.replace('-', "_") == key && !key.contains('-')))
            .ok_or_else(|| {
                PyTypeError::new_err(format!(
                    "{}() got an unexpected keyword argument '{key}'",
                    command.get_name()
                ))
            })?;
        let flag = format!("--{}", arg.get_long().unwrap_or_default());
        let takes_value = arg.get_action().takes_values();
        if value.is_none() {
            continue;
        }
        let is_bool = value.is_instance_of::<PyBool>()
            || numpy_bool.as_ref().is_some_and(|b| value.is_instance(b).unwrap_or(false));
        if !takes_value {
            if !is_bool {
                return Err(PyTypeError::new_err(format!(
                    "{key} takes True or False, not {}",
                    value.get_type().name()?
                )));
            }
            if value.is_truthy()? {
                words.push(flag);
            }
            continue;
        }
        if is_bool {
            return Err(PyTypeError::new_err(format!("{key} takes a value, not True or False")));
        }
        let listed = value.is_instance_of::<PyList>() || value.is_instance_of::<pyo3::types::PyTuple>();
        if listed
            && matches!(arg.get_action(), clap::ArgAction::Append)
            && arg.get_value_delimiter().is_none()
        {
            // A repeatable option (`bound=["c1a=1:10", ...]`): one word each.
            for item in value.try_iter()? {
                words.push(format!("{flag}={}", word_value(&key, &item?, &fspath, &index)?));
            }
            continue;
        }
        let text = if listed && arg.get_value_delimiter().is_some() {
            // A list option (`agents=[20, 45]`): its values, comma-separated.
            let mut texts = Vec::new();
            for item in value.try_iter()? {
                texts.push(word_value(&key, &item?, &fspath, &index)?);
            }
            texts.join(",")
        } else {
            word_value(&key, &value, &fspath, &index)?
        };
        words.push(format!("{flag}={text}"));
    }
    Ok(words)
}

/// One value of option `key` as its text: a string as is, a path through
/// `os.fspath`, an integer (anything with `__index__`) in decimal, another
/// number through `float()` in its shortest form.
fn word_value(
    key: &str,
    value: &Bound<'_, PyAny>,
    fspath: &Bound<'_, PyAny>,
    index: &Bound<'_, PyAny>,
) -> PyResult<String> {
    if value.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!("{key} takes a value, not True or False")));
    }
    let utf8 = |text: &Bound<'_, PyAny>| {
        text.extract::<String>().map_err(|_| {
            InputError::new_err(format!("{key}: {} is not UTF-8 text, as an option's value must be", text))
        })
    };
    if value.is_instance_of::<PyString>() {
        utf8(value)
    } else if value.hasattr("__fspath__")? {
        utf8(&fspath.call1((value,))?)
    } else if let Ok(whole) = index.call1((value,)) {
        whole.str()?.extract::<String>()
    } else if let Ok(real) = value.extract::<f64>() {
        Ok(format!("{real:?}"))
    } else {
        Err(PyTypeError::new_err(format!(
            "{key}: expected a number, a string, a path or a bool, not {}",
            value.get_type().name()?
        )))
    }
}

/// The six gains of a `gains=` dict (`c1a`, `c2a`, `c1b`, `c2b`, `c1t`,
/// `c2t`, each a number), if `gains` is one; checked with the run.
fn given_gains(options: Option<&Bound<'_, PyDict>>) -> PyResult<Option<Gains>> {
    let Some(gains) = options.map(|o| o.get_item("gains")).transpose()?.flatten() else { return Ok(None) };
    let Ok(gains) = gains.cast::<PyDict>() else { return Ok(None) };
    const NAMES: [&str; 6] = ["c1a", "c2a", "c1b", "c2b", "c1t", "c2t"];
    for key in gains.keys() {
        let key: String = key.extract()?;
        if !NAMES.contains(&key.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "gains: unknown gain '{key}' (the gains are {})",
                NAMES.join(", ")
            )));
        }
    }
    let mut values = [0f32; 6];
    for (value, name) in values.iter_mut().zip(NAMES) {
        let given = gains
            .get_item(name)?
            .ok_or_else(|| PyTypeError::new_err(format!("gains: '{name}' is missing")))?;
        *value = given
            .extract::<f64>()
            .map_err(|_| PyTypeError::new_err(format!("gains: '{name}' is not a number")))?
            as f32;
    }
    let [c1a, c2a, c1b, c2b, c1t, c2t] = values;
    Ok(Some(Gains { c1a, c2a, c1b, c2b, c1t, c2t }))
}

/// Parses `words` as the command line's `simulate` options; a defect is
/// a `flocktune.OptionsError` with clap's message (its lines before the
/// usage, joined).
fn parse_options<T: clap::Parser>(words: &[String]) -> PyResult<T> {
    T::try_parse_from(words).map_err(|e| {
        let text = e.render().to_string();
        let said: Vec<&str> = text
            .lines()
            .take_while(|l| !l.starts_with("Usage:"))
            .map(|l| l.trim().trim_start_matches("error: "))
            .filter(|l| !l.is_empty())
            .collect();
        OptionsError::new_err(said.join(" "))
    })
}

/// Watches a run on a worker thread: keeps its steps, says which step it
/// is at, and stops the run when the caller's thread asks.
struct Watch<'a> {
    kept: Trajectory,
    at: &'a AtomicU32,
    stop: &'a AtomicBool,
}

/// The run was stopped by its caller (Ctrl-C, or the progress callback raised).
#[derive(Debug)]
struct Stopped;

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stopped by its caller")
    }
}

impl Observer for Watch<'_> {
    type Error = Stopped;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, sim: &Simulation<D>) -> Result<(), Stopped> {
        let Ok(()) = self.kept.observe(m, sim);
        self.at.store(m.step, Ordering::Relaxed);
        if self.stop.load(Ordering::Relaxed) {
            return Err(Stopped);
        }
        Ok(())
    }
}

thread_local! {
    /// Whether this thread is watching a run ([`run_watched`]).
    static WATCHING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `work` on a thread of its own with the interpreter's lock
/// released, while this thread (the caller's, where Python sees Ctrl-C)
/// checks for signals and calls `progress(at, total)` every tenth of a
/// second; an exception from either sets `stop`, which the work watches,
/// and is returned once it ended.
fn run_watched<T: Send>(
    py: Python<'_>,
    progress: Option<&Py<PyAny>>,
    total: u32,
    at: &AtomicU32,
    stop: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> (T, Option<PyErr>) {
    /// Clears [`WATCHING`] however the watch ends (a panic included).
    struct Watching;
    impl Drop for Watching {
        fn drop(&mut self) {
            WATCHING.with(|w| w.set(false));
        }
    }
    WATCHING.with(|w| w.set(true));
    let _watching = Watching;
    py.detach(|| {
        std::thread::scope(|scope| {
            let (done, ended) = std::sync::mpsc::channel::<()>();
            let worker = scope.spawn(move || {
                let value = work();
                let _ = done.send(());
                value
            });
            let mut raised = None;
            let mut tick = || {
                if raised.is_some() {
                    return;
                }
                let said = Python::attach(|py| {
                    py.check_signals()?;
                    if let Some(progress) = progress {
                        progress.call1(py, (at.load(Ordering::Relaxed), total))?;
                    }
                    Ok::<(), PyErr>(())
                });
                if let Err(e) = said {
                    stop.store(true, Ordering::Relaxed);
                    raised = Some(e);
                }
            };
            // Until the work ends (or panics, dropping its sender).
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                ended.recv_timeout(Duration::from_millis(100))
            {
                tick();
            }
            let value = worker.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            // The last step's progress, and a Ctrl-C pressed at the very end.
            tick();
            (value, raised)
        })
    })
}

/// A finished run: its kept steps' states and measurements as arrays, and
/// its summary.
#[pyclass(module = "flocktune", frozen, name = "Run")]
struct PyRun {
    /// The steps kept, shape (rows,).
    #[pyo3(get)]
    step: Py<PyAny>,
    /// Time t = k dt of each step kept, shape (rows,).
    #[pyo3(get)]
    t: Py<PyAny>,
    /// Every robot's position, shape (rows, n, d).
    #[pyo3(get)]
    positions: Py<PyAny>,
    /// Every robot's velocity, shape (rows, n, d).
    #[pyo3(get)]
    velocities: Py<PyAny>,
    /// The target's position, shape (rows, d).
    #[pyo3(get)]
    target: Py<PyAny>,
    /// The centre of mass, shape (rows, d).
    #[pyo3(get)]
    com: Py<PyAny>,
    /// Per-step measurements (the columns of metrics.csv), each of shape
    /// (rows,): float64, NaN where a step has none; counts (pairs, edges,
    /// components, dropped) int64.
    #[pyo3(get)]
    metrics: Py<PyAny>,
    /// The summary, as `simulate --json` prints it.
    #[pyo3(get)]
    summary: Py<PyAny>,
}

#[pymethods]
impl PyRun {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let shape = self.positions.bind(py).getattr("shape")?.repr()?.extract::<String>()?;
        Ok(format!("<flocktune.Run positions {shape}>"))
    }
}

/// `value` (JSON) as Python objects, through Python's own json module
/// (its floats read back exactly).
fn json_to_py<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| RunError::new_err(e.to_string()))?;
    py.import("json")?.getattr("loads")?.call1((text,))
}

/// `kept` as the arrays of a run of `n` robots in `d` dimensions.
fn arrays(
    py: Python<'_>,
    kept: Trajectory,
    n: usize,
    d: usize,
    summary: Bound<'_, PyAny>,
) -> PyResult<PyRun> {
    let rows = kept.steps.len();
    let shape_error = |e: numpy::ndarray::ShapeError| RunError::new_err(e.to_string());
    let positions = Array3::from_shape_vec((rows, n, d), kept.positions).map_err(shape_error)?;
    let velocities = Array3::from_shape_vec((rows, n, d), kept.velocities).map_err(shape_error)?;
    let per_step =
        |f: &dyn Fn(&StepMetrics) -> f64| Array1::from_iter(kept.steps.iter().map(f)).into_pyarray(py);
    let vectors = |f: &dyn Fn(&StepMetrics) -> &[f64]| {
        let flat: Vec<f64> = kept.steps.iter().flat_map(|m| f(m).iter().copied()).collect();
        Array2::from_shape_vec((rows, d), flat).map_err(shape_error)
    };
    let counts =
        |f: &dyn Fn(&StepMetrics) -> i64| Array1::from_iter(kept.steps.iter().map(f)).into_pyarray(py);
    let metrics = PyDict::new(py);
    let none = f64::NAN;
    metrics.set_item("com_error", per_step(&|m| m.com_error))?;
    metrics.set_item("target_distance_sum", per_step(&|m| m.target_distance_sum))?;
    metrics.set_item("min_pair_distance", per_step(&|m| m.min_pair_distance.unwrap_or(none)))?;
    metrics.set_item("colliding_pairs", counts(&|m| m.colliding_pairs as i64))?;
    metrics.set_item("min_obstacle_clearance", per_step(&|m| m.min_obstacle_clearance.unwrap_or(none)))?;
    metrics.set_item("edges", counts(&|m| m.edges as i64))?;
    metrics.set_item("components", counts(&|m| m.components as i64))?;
    metrics.set_item("formation_variance", per_step(&|m| m.formation_variance.unwrap_or(none)))?;
    metrics.set_item("iteration_difference", per_step(&|m| m.iteration_difference.unwrap_or(none)))?;
    metrics.set_item("dropped_neighbours", counts(&|m| i64::from(m.dropped_neighbours)))?;
    metrics.set_item("dropped_obstacles", counts(&|m| i64::from(m.dropped_obstacles)))?;
    Ok(PyRun {
        step: Array1::from_iter(kept.steps.iter().map(|m| i64::from(m.step)))
            .into_pyarray(py)
            .into_any()
            .unbind(),
        t: per_step(&|m| m.t).into_any().unbind(),
        positions: positions.into_pyarray(py).into_any().unbind(),
        velocities: velocities.into_pyarray(py).into_any().unbind(),
        target: vectors(&|m| &m.target)?.into_pyarray(py).into_any().unbind(),
        com: vectors(&|m| &m.com)?.into_pyarray(py).into_any().unbind(),
        metrics: metrics.into_any().unbind(),
        summary: summary.unbind(),
    })
}

/// The options of `name` (parsed by `T`, whose run options `run` gives)
/// and the validated run they ask for, its notes warned at the caller's
/// line; a call from a progress callback or a `progress` that cannot be
/// called is refused first.
fn asked_run<T: clap::Parser>(
    py: Python<'_>,
    name: &str,
    progress: Option<&Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
    run: fn(&mut T) -> &mut RunArgs,
) -> PyResult<(T, flocktune::sim::RunSpec)> {
    check_call(py, name, progress)?;
    let words = words(options, &<T as clap::CommandFactory>::command())?;
    let gains = given_gains(options)?;
    let mut parsed: T = parse_options(&words)?;
    if let Some(gains) = gains {
        run(&mut parsed).gains = Some(GainSource::Values(gains));
    }
    let built = build_spec(run(&mut parsed)).map_err(|e| options_error(&e))?;
    warn_notes(py, &built.notes)?;
    Ok((parsed, built.spec))
}

/// Runs one simulation with the command line's `simulate` options as
/// keyword arguments; returns a `Run`. `progress`, if given, is called as
/// `progress(step, steps)` about ten times a second; Ctrl-C stops the
/// run with `KeyboardInterrupt`. The interpreter's lock is released while
/// it runs.
#[pyfunction]
#[pyo3(signature = (*, progress = None, **options))]
fn simulate(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyRun> {
    let (options, spec) =
        asked_run::<SimulateOptions>(py, "simulate", progress.as_ref(), options, |o| &mut o.run)?;
    let warn = py.import("warnings")?.getattr("warn")?;
    let kept = Trajectory::for_run(&spec, options.record_every.unwrap_or(1))
        .map_err(|e| OptionsError::new_err(e.to_string()))?;
    let pool = args::pool(options.run.threads).map_err(|e| options_error(&e))?;
    let (at, stop) = (AtomicU32::new(0), AtomicBool::new(false));
    let mut watch = Watch { kept, at: &at, stop: &stop };
    let (summary, raised) = run_watched(py, progress.as_ref(), spec.steps, &at, &stop, || {
        pool.install(|| run_observed(&spec, &mut NoRemote, &mut watch))
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let summary = match summary {
        Ok(s) => s,
        Err(e) => return Err(RunError::new_err(chain(&e))),
    };
    // What the command line prints as warnings after the run.
    for w in &summary.warnings {
        warn.call1((w.to_string(), py.get_type::<PyUserWarning>(), 2))?;
    }
    let mut kept = watch.kept;
    kept.finish();
    let summary = json_to_py(py, &summary)?;
    arrays(py, kept, spec.agents, usize::from(spec.scenario.dimension), summary)
}

/// The options of `verify` as the command line parses them (those that
/// say what is verified; not where its report goes).
#[derive(clap::Parser)]
#[command(name = "verify", no_binary_name = true, disable_help_flag = true)]
struct VerifyOptions {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    trial: flocktune::options::verify::TrialArgs,
}

/// A verification: every trial's measurements as arrays, and the summary.
#[pyclass(module = "flocktune", frozen, name = "Verification")]
struct PyVerification {
    /// Per trial (in trial order), each measurement of `verify --json`'s
    /// `trials` as an array of shape (trials,): int64 for counts, float64
    /// (NaN where a trial has none) for measures, bool for flags; `faults`
    /// as a list (a dict per trial, None where the run had no faults).
    #[pyo3(get)]
    trials: Py<PyAny>,
    /// The summary, as `verify --json` gives it for the gains.
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// The six gains verified (each the shortest decimal of its `f32`).
    #[pyo3(get)]
    gains: Py<PyAny>,
    /// The seed the trials' seeds were drawn from.
    #[pyo3(get)]
    seed: u64,
}

#[pymethods]
impl PyVerification {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let s = self.summary.bind(py);
        Ok(format!(
            "<flocktune.Verification {} trials, {} with contacts>",
            s.get_item("trials")?,
            s.get_item("trials_with_contacts")?
        ))
    }
}

/// One column of per-trial values, as built: whole numbers until a value
/// is not one, then reals (None as NaN), or bools, or (for the keys
/// listed, and any other) JSON values.
enum Column {
    Ints(Vec<i64>),
    Reals(Vec<f64>),
    Bools(Vec<bool>),
    Values(Vec<serde_json::Value>),
}

impl Column {
    /// The column after `v` joins it.
    fn push(self, v: serde_json::Value) -> Self {
        use serde_json::Value;
        match (self, v) {
            (Self::Ints(mut c), Value::Number(n)) if n.as_i64().is_some() => {
                c.push(n.as_i64().unwrap_or_default());
                Self::Ints(c)
            }
            (Self::Ints(c), v @ (Value::Number(_) | Value::Null)) => {
                Self::Reals(c.into_iter().map(|x| x as f64).collect()).push(v)
            }
            (Self::Reals(mut c), Value::Number(n)) => {
                c.push(n.as_f64().unwrap_or(f64::NAN));
                Self::Reals(c)
            }
            (Self::Reals(mut c), Value::Null) => {
                c.push(f64::NAN);
                Self::Reals(c)
            }
            (Self::Bools(mut c), Value::Bool(b)) => {
                c.push(b);
                Self::Bools(c)
            }
            (Self::Values(mut c), v) => {
                c.push(v);
                Self::Values(c)
            }
            (Self::Ints(c), v) => Self::Values(c.into_iter().map(Value::from).collect()).push(v),
            (Self::Reals(c), v) => Self::Values(
                c.into_iter().map(|x| if x.is_nan() { Value::Null } else { Value::from(x) }).collect(),
            )
            .push(v),
            (Self::Bools(c), v) => Self::Values(c.into_iter().map(Value::from).collect()).push(v),
        }
    }

    /// An empty column for a first value `v` (a list for `listed`).
    fn start(v: &serde_json::Value, listed: bool) -> Self {
        match v {
            _ if listed => Self::Values(Vec::new()),
            serde_json::Value::Bool(_) => Self::Bools(Vec::new()),
            serde_json::Value::Null => Self::Reals(Vec::new()),
            serde_json::Value::Number(n) if n.as_i64().is_some() => Self::Ints(Vec::new()),
            serde_json::Value::Number(_) => Self::Reals(Vec::new()),
            _ => Self::Values(Vec::new()),
        }
    }
}

/// `rows` (each serialised as `verify --json` writes it) as a dict of
/// columns in the serialisation's field order: int64 where every value is
/// an integer, float64 where each is a number or null (as NaN), bool where
/// each is a bool, else (and for the keys `listed`) a list. Built a row at
/// a time: no more than the columns are held.
fn columns<'py, T: serde::Serialize>(
    py: Python<'py>,
    rows: &[T],
    listed: &[&str],
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let Some(first) = rows.first() else { return Ok(out) };
    // The field order, from the first row as Python's json reads it.
    let order: Vec<String> = json_to_py(py, first)?.cast::<PyDict>()?.keys().extract()?;
    let mut built: Vec<Option<Column>> = Vec::new();
    for (k, row) in rows.iter().enumerate() {
        let serde_json::Value::Object(mut fields) =
            serde_json::to_value(row).map_err(|e| RunError::new_err(e.to_string()))?
        else {
            return Err(RunError::new_err("a trial is not a JSON object"));
        };
        if k == 0 {
            built = order
                .iter()
                .map(|key| fields.get(key).map(|v| Column::start(v, listed.contains(&key.as_str()))))
                .collect();
        }
        for (key, column) in order.iter().zip(built.iter_mut()) {
            let v = fields.remove(key).unwrap_or(serde_json::Value::Null);
            *column = column.take().map(|c| c.push(v));
        }
    }
    for (key, column) in order.iter().zip(built) {
        match column {
            Some(Column::Ints(c)) => out.set_item(key, Array1::from(c).into_pyarray(py))?,
            Some(Column::Reals(c)) => out.set_item(key, Array1::from(c).into_pyarray(py))?,
            Some(Column::Bools(c)) => out.set_item(key, Array1::from(c).into_pyarray(py))?,
            Some(Column::Values(c)) => {
                let list = PyList::empty(py);
                for v in &c {
                    list.append(json_to_py(py, v)?)?;
                }
                out.set_item(key, list)?;
            }
            None => {}
        }
    }
    Ok(out)
}

/// Refuses a call from inside another run's progress callback, a
/// `progress` that cannot be called, and a `FLOCKTUNE_SIMD` that names no
/// registers or others than the process's steps were fixed to
/// (`sim::Registers::checked`).
fn check_call(py: Python<'_>, name: &str, progress: Option<&Py<PyAny>>) -> PyResult<()> {
    if WATCHING.with(std::cell::Cell::get) {
        return Err(PyRuntimeError::new_err(format!(
            "flocktune.{name} cannot run inside a progress callback of another run"
        )));
    }
    flocktune::sim::Registers::checked().map_err(|e| OptionsError::new_err(e.to_string()))?;
    if let Some(progress) = progress {
        if !progress.bind(py).is_callable() {
            return Err(PyTypeError::new_err("progress must be callable as progress(done, total)"));
        }
    }
    Ok(())
}

/// The notes of a run's options as Python warnings at the caller's line.
fn warn_notes(py: Python<'_>, notes: &[flocktune::options::Note]) -> PyResult<()> {
    let warn = py.import("warnings")?.getattr("warn")?;
    for note in notes {
        let category = match note.level {
            NoteLevel::Warning => py.get_type::<PyUserWarning>(),
            _ => py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
        };
        // Level 2: the caller of the package's function.
        warn.call1((note.text.clone(), category, 2))?;
    }
    Ok(())
}

/// `e` as the Python exception of its class: what the options ask for
/// that no verification can do is an `OptionsError`.
fn verify_error(e: &flocktune::verify::VerifyError) -> PyErr {
    use flocktune::verify::VerifyError as V;
    match e {
        V::NoTrials | V::TooManyTrials(_) | V::FixedStart | V::Spec(_) => OptionsError::new_err(chain(e)),
        _ => RunError::new_err(chain(e)),
    }
}

/// Verifies gains over random trials with the command line's `verify`
/// options as keyword arguments (`trials`, `worst` and those of a run);
/// returns a `Verification`. `progress`, if given, is called as
/// `progress(trials_done, trials)` about ten times a second; Ctrl-C
/// stops it with `KeyboardInterrupt`. The interpreter's lock is released
/// while it runs.
#[pyfunction]
#[pyo3(signature = (*, progress = None, **options))]
fn verify(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyVerification> {
    let (options, spec) =
        asked_run::<VerifyOptions>(py, "verify", progress.as_ref(), options, |o| &mut o.run)?;
    if let Some((target, robot)) = flocktune::metrics::Reach::of(&spec).outrun_by(&spec) {
        let text = flocktune::metrics::Warning::TargetOutruns { target, robot }.to_string();
        py.import("warnings")?.getattr("warn")?.call1((text, py.get_type::<PyUserWarning>(), 2))?;
    }
    let (pool, note) = args::pool_for(&spec, options.run.threads).map_err(|e| options_error(&e))?;
    warn_notes(py, note.as_slice())?;
    let seed = options.run.seed.unwrap_or(1);
    let (at, stop) = (AtomicU32::new(0), AtomicBool::new(false));
    // Trials end on several threads: the count only grows.
    let done = |n: usize| {
        at.fetch_max(u32::try_from(n).unwrap_or(u32::MAX), Ordering::Relaxed);
    };
    let (trials, raised) = run_watched(py, progress.as_ref(), options.trial.trials, &at, &stop, || {
        flocktune::verify::verify_until(&spec, options.trial.trials, seed, &pool, &done, &stop)
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let trials = trials.map_err(|e| verify_error(&e))?;
    let summary = flocktune::verify::VerifySummary::of(&trials, options.trial.worst);
    Ok(PyVerification {
        trials: columns(py, &trials, &["faults"])?.into_any().unbind(),
        summary: json_to_py(py, &summary)?.unbind(),
        gains: json_to_py(py, spec.gains.get())?.unbind(),
        seed,
    })
}

/// A gain blob (plain or signed): its bytes, validated by the firmware's
/// own decoder, and every field of it, as `flocktune inspect` shows them.
#[pyclass(module = "flocktune", frozen, name = "Blob")]
struct PyBlob {
    opened: flocktune::input::blob::OpenedBlob,
    bytes: Vec<u8>,
    /// Every field, as `inspect --json` prints them (the default policy's
    /// verdict); each attribute a fresh Python object of one.
    fields: serde_json::Value,
}

impl PyBlob {
    /// `bytes` opened (a signed blob's signature is not checked), from `whence`.
    fn open(bytes: Vec<u8>, whence: &str) -> PyResult<Self> {
        use flocktune_firmware::deploy::trust;
        if bytes.starts_with(&trust::KEY_SET_MAGIC) || bytes.starts_with(&trust::KEYS_MAGIC) {
            return Err(InputError::new_err(format!("{whence} holds keys, not a gain blob")));
        }
        let opened = flocktune::input::blob::open_blob(&bytes, None)
            .map_err(|e| InputError::new_err(format!("{whence} is not a valid gain blob: {e}")))?;
        let fields = opened
            .describe(&flocktune_firmware::deploy::policy::GainPolicy::DEFAULT)
            .map_err(|e| Error::new_err(e.to_string()))?;
        Ok(Self { opened, bytes, fields })
    }

    /// Field `key` of the description, a fresh object (None if absent).
    fn field(&self, py: Python<'_>, key: &str) -> PyResult<Py<PyAny>> {
        Ok(json_to_py(py, self.fields.get(key).unwrap_or(&serde_json::Value::Null))?.unbind())
    }

    /// A TOML twin (`whence`, for messages) packed into a blob; a
    /// certificate that does not bind its gains left out, with a warning
    /// at the caller's line.
    fn packed(py: Python<'_>, text: &str, whence: &str) -> PyResult<Self> {
        let parsed = flocktune::input::gains::parse_twin(text)
            .map_err(|e| InputError::new_err(format!("{whence}: {e}")))?;
        if let Some(why) = parsed.dropped {
            let warn = py.import("warnings")?.getattr("warn")?;
            // Level 1: a native method's caller is the frame Python sees first.
            warn.call1((
                format!("{whence}: {why}; the blob is packed without it, as unverified gains"),
                py.get_type::<PyUserWarning>(),
                1,
            ))?;
        }
        Self::of_record(parsed.blob.record())
    }

    /// A validated record as a (plain) blob.
    fn of_record(record: &flocktune_shared::GainRecord) -> PyResult<Self> {
        let bytes =
            flocktune::input::blob::encode_blob(record).map_err(|e| InputError::new_err(e.to_string()))?;
        Self::open(bytes, "the packed blob")
    }
}

#[pymethods]
impl PyBlob {
    /// Reads a gain blob file (plain or signed; a signature is not checked).
    #[staticmethod]
    fn read(path: std::path::PathBuf) -> PyResult<Self> {
        let bytes = flocktune::files::read_bounded(&path, flocktune::limits::MAX_GAINS_BYTES)
            .map_err(|e| InputError::new_err(e.to_string()))?;
        Self::open(bytes, &path.display().to_string())
    }

    /// A blob from its bytes (a `bytes` object).
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        if data.len() as u64 > flocktune::limits::MAX_GAINS_BYTES {
            return Err(InputError::new_err(format!(
                "{} bytes: a gains file has at most {}",
                data.len(),
                flocktune::limits::MAX_GAINS_BYTES
            )));
        }
        Self::open(data.to_vec(), "the bytes")
    }

    /// Packs a TOML twin (a file, as `flocktune pack` reads it) into a
    /// blob; a certificate that does not bind the twin's gains is left
    /// out, with a warning.
    #[staticmethod]
    fn pack(py: Python<'_>, twin: std::path::PathBuf) -> PyResult<Self> {
        let text = flocktune::files::read_text_bounded(&twin, flocktune::limits::MAX_GAINS_BYTES)
            .map_err(|e| InputError::new_err(e.to_string()))?;
        Self::packed(py, &text, &format!("gains file {}", twin.display()))
    }

    /// Packs a TOML twin given as text (see `pack`).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        Self::packed(py, text, "the twin")
    }

    /// Writes the blob's bytes to `path` (beside it, then renamed into
    /// place); refuses a secret key, and a file of another kind unless `force`.
    #[pyo3(signature = (path, *, force = false))]
    fn write(&self, path: std::path::PathBuf, force: bool) -> PyResult<()> {
        use flocktune::files::{OutputFile, OutputKind};
        let kind = if self.opened.envelope.is_some() { OutputKind::SignedBlob } else { OutputKind::Blob };
        OutputFile::check(&path, &[], kind, force)
            .and_then(|out| out.write(&self.bytes))
            .map_err(|e| OutputError::new_err(chain(&e)))
    }

    /// Every field, as `flocktune inspect --json` prints them, judged by
    /// the certificate policy asking for `min_trials` trials (as
    /// `inspect --min-trials`).
    #[pyo3(signature = (*, min_trials = None))]
    fn inspect(&self, py: Python<'_>, min_trials: Option<i64>) -> PyResult<Py<PyAny>> {
        use flocktune_firmware::deploy::policy::GainPolicy;
        let max = flocktune::limits::MAX_TRIALS;
        let policy = match min_trials {
            None => GainPolicy::DEFAULT,
            Some(n) => u32::try_from(n)
                .ok()
                .filter(|&n| (1..=max).contains(&n))
                .and_then(GainPolicy::new)
                .ok_or_else(|| OptionsError::new_err(format!("--min-trials {n} is not in 1..={max}")))?,
        };
        let value = self.opened.describe(&policy).map_err(|e| Error::new_err(e.to_string()))?;
        Ok(json_to_py(py, &value)?.unbind())
    }

    /// The blob's TOML twin (what `flocktune pack` reads back to the same blob).
    fn to_toml(&self) -> String {
        flocktune::input::GainTwin::of(self.opened.blob.record()).to_toml("a gain blob")
    }

    /// The blob's bytes, as a file holds them.
    fn __bytes__<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.bytes)
    }

    /// The six gains, each the shortest decimal that reads back as its
    /// `f32` (as the twin and `verify --json` write them).
    #[getter]
    fn gains(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        Ok(json_to_py(py, &self.opened.blob.record().gains)?.unbind())
    }

    /// The blob's format version.
    #[getter]
    fn version(&self) -> u16 {
        self.opened.blob.version()
    }

    /// The flock size it was tuned for.
    #[getter]
    fn agents(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "agents")
    }

    /// The scenario it was tuned on.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "scenario")
    }

    /// The robot it was made for (radius, limits, lag).
    #[getter]
    fn robot(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "robot")
    }

    /// Its certificate (the verification it passed), or None.
    #[getter]
    fn certificate(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "certificate")
    }

    /// The conditions its certificate's trials ran under, or None.
    #[getter]
    fn conditions(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let conditions = self.fields.get("certificate").and_then(|c| c.get("conditions"));
        Ok(json_to_py(py, conditions.unwrap_or(&serde_json::Value::Null))?.unbind())
    }

    /// The safety filter's settings it carries, or None.
    #[getter]
    fn safety(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "safety")
    }

    /// `certified`, `unverified` or why not, under the default policy.
    #[getter]
    fn verification(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "verification")
    }

    /// The 95 % upper bound on a run's risk its certificate gives (rule V4), or None.
    #[getter]
    fn risk_bound(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "risk_bound")
    }

    /// A signed blob's key, fleet and sequence (its signature not checked), or None.
    #[getter]
    fn signed(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.field(py, "signed")
    }

    /// Blobs are equal when their bytes are.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyBlob>().is_ok_and(|o| o.get().bytes == self.bytes)
    }

    /// `<flocktune.Blob vV N robots, verdict>`.
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "<flocktune.Blob v{} {} robots, {}>",
            self.version(),
            self.agents(py)?,
            self.verification(py)?
        ))
    }
}

/// The options of `optimize` as the command line parses them.
#[derive(clap::Parser)]
#[command(name = "optimize", no_binary_name = true, disable_help_flag = true)]
struct OptimizeOptions {
    #[command(flatten)]
    job: flocktune::options::optimize::OptimizeArgs,
}

/// An optimisation job's outcome: the gains each flock size ships, their
/// blobs, and the search's history as arrays.
#[pyclass(module = "flocktune", frozen, name = "Optimization")]
struct PyOptimization {
    /// The flock sizes tuned, in order.
    #[pyo3(get)]
    sizes: Vec<usize>,
    /// Per flock size, the six gains shipped (the verified string, else the best).
    #[pyo3(get)]
    best: Py<PyDict>,
    /// Per flock size, the blob written (`gains-N.blob`).
    #[pyo3(get)]
    blobs: Py<PyDict>,
    /// One row per flock size and generation, the columns of history.csv
    /// as arrays (int64 counts, float64 scores).
    #[pyo3(get)]
    history: Py<PyDict>,
    /// The optimisation folder written.
    #[pyo3(get)]
    out: std::path::PathBuf,
}

impl PyOptimization {
    /// The only flock size's entry of `of`; a job of several sizes names them.
    fn only<'py>(&self, py: Python<'py>, of: &Py<PyDict>, what: &str) -> PyResult<Bound<'py, PyAny>> {
        match self.sizes.as_slice() {
            [n] => {
                of.bind(py).get_item(n)?.ok_or_else(|| RunError::new_err(format!("no {what} for {n} robots")))
            }
            sizes => Err(pyo3::exceptions::PyValueError::new_err(format!(
                "the job tuned {} flock sizes ({sizes:?}): take {what} from its dict by size",
                sizes.len()
            ))),
        }
    }
}

#[pymethods]
impl PyOptimization {
    /// The six gains shipped, for a job of one flock size.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.only(py, &self.best, "best")
    }

    /// The blob written, for a job of one flock size.
    #[getter]
    fn blob<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.only(py, &self.blobs, "blobs")
    }

    fn __repr__(&self) -> String {
        format!("<flocktune.Optimization sizes {:?} in {}>", self.sizes, self.out.display())
    }
}

/// Watches a job on a worker thread: counts the generations done (those
/// a resumed job starts after too), and keeps what its events say.
struct JobWatch<'a> {
    done: u32,
    at: &'a AtomicU32,
    said: Vec<flocktune::options::Note>,
}

impl flocktune::jobs::optimize::Progress for JobWatch<'_> {
    fn event(&mut self, event: flocktune::jobs::optimize::Event<'_>) {
        use flocktune::jobs::optimize::Event;
        match event {
            Event::Started { resumed_from: Some(g), .. } => self.done += g + 1,
            Event::Generation { .. } => self.done += 1,
            _ => {}
        }
        self.at.store(self.done, Ordering::Relaxed);
        self.said.extend(event.said());
    }
}

/// A history's columns as arrays: int64 counts, float64 scores.
fn history_arrays<'py>(
    py: Python<'py>,
    columns: Vec<(&'static str, flocktune::output::optimization::HistoryColumn)>,
) -> PyResult<Bound<'py, PyDict>> {
    use flocktune::output::optimization::HistoryColumn;
    let out = PyDict::new(py);
    for (name, column) in columns {
        match column {
            HistoryColumn::Counts(v) => {
                let v: Vec<i64> = v.into_iter().map(|n| i64::try_from(n).unwrap_or(i64::MAX)).collect();
                out.set_item(name, Array1::from(v).into_pyarray(py))?;
            }
            HistoryColumn::Values(v) => out.set_item(name, Array1::from(v).into_pyarray(py))?,
            _ => return Err(RunError::new_err(format!("history column {name} of an unknown kind"))),
        }
    }
    Ok(out)
}

/// Tunes the gains with the command line's `optimize` options as keyword
/// arguments (`out`, the folder to write, is required); returns an
/// `Optimization`. `progress`, if given, is called as
/// `progress(generations_done, generations)` about ten times a second
/// (G + 1 generations per flock size: the initial population is the
/// first). Ctrl-C (or an exception from `progress`) stops the job after
/// the generation it is in, or within a step of its certification's
/// trials, its checkpoint kept: the same call with `resume=True`
/// continues it. The interpreter's lock is released while it runs.
#[pyfunction]
#[pyo3(signature = (*, progress = None, **options))]
fn optimize(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyOptimization> {
    use flocktune::jobs::optimize as job;
    check_call(py, "optimize", progress.as_ref())?;
    if !options.is_some_and(|o| o.contains("out").unwrap_or(false)) {
        return Err(PyTypeError::new_err("optimize() needs out=, the optimisation folder to write"));
    }
    let words = words(options, &<OptimizeOptions as clap::CommandFactory>::command())?;
    let options: OptimizeOptions = parse_options(&words)?;
    let asked = options.job.job().map_err(|e| options_error(&e))?;
    warn_notes(py, &asked.notes)?;
    let planned = job::plan(&asked.spec).map_err(|e| OptionsError::new_err(chain(&e)))?;
    let (pool, note) = match planned.largest_run() {
        Some(run) => args::pool_for(run, asked.threads),
        None => args::pool(asked.threads).map(|pool| (pool, None)),
    }
    .map_err(|e| options_error(&e))?;
    warn_notes(py, note.as_slice())?;
    if let Some((target, robot)) =
        planned.largest_run().and_then(|run| flocktune::metrics::Reach::of(run).outrun_by(run))
    {
        let text = flocktune::metrics::Warning::TargetOutruns { target, robot }.to_string();
        py.import("warnings")?.getattr("warn")?.call1((text, py.get_type::<PyUserWarning>(), 2))?;
    }
    let total = u32::try_from(planned.sizes().len())
        .unwrap_or(u32::MAX)
        .saturating_mul(planned.config().generations.saturating_add(1));
    let (at, stop) = (AtomicU32::new(0), AtomicBool::new(false));
    let run_options =
        job::RunOptions { out: &asked.out, resume: asked.resume, gif: asked.gif, stop: Some(&stop) };
    let mut watch = JobWatch { done: 0, at: &at, said: Vec::new() };
    let (outcomes, raised) = run_watched(py, progress.as_ref(), total, &at, &stop, || {
        job::run(&planned, &run_options, &pool, &mut watch)
    });
    warn_notes(py, &watch.said)?;
    let warn = py.import("warnings")?.getattr("warn")?;
    if let Some(e) = raised {
        let said = match &outcomes {
            // Stopped (or failed) while the exception was raised.
            Err(stopped) => chain(stopped),
            Ok(_) => format!(
                "the job had finished when it was stopped: its folder {} is written",
                asked.out.display()
            ),
        };
        warn.call1((said, py.get_type::<PyUserWarning>(), 2))?;
        return Err(e);
    }
    let outcomes = outcomes.map_err(|e| RunError::new_err(chain(&e)))?;
    let (best, blobs) = (PyDict::new(py), PyDict::new(py));
    for r in &outcomes {
        let gains = flocktune_shared::Gains::from_array(r.best().string);
        best.set_item(r.agents, json_to_py(py, &gains)?)?;
        let path = asked.out.join(format!("gains-{}.blob", r.agents));
        blobs.set_item(r.agents, PyBlob::read(path)?)?;
    }
    let history = history_arrays(py, flocktune::output::optimization::history_columns(&outcomes))?;
    Ok(PyOptimization {
        sizes: outcomes.iter().map(|r| r.agents).collect(),
        best: best.unbind(),
        blobs: blobs.unbind(),
        history: history.unbind(),
        out: asked.out,
    })
}

/// The command line's options of `command` (`simulate`, `verify` or
/// `optimize`) as (keyword, help) pairs, for the package's documentation
/// and checks.
#[pyfunction]
fn options_of<'py>(py: Python<'py>, command: &str) -> PyResult<Bound<'py, PyList>> {
    use clap::CommandFactory;
    let command = match command {
        "simulate" => SimulateOptions::command(),
        "verify" => VerifyOptions::command(),
        "optimize" => OptimizeOptions::command(),
        other => return Err(pyo3::exceptions::PyValueError::new_err(format!("no command `{other}`"))),
    };
    let list = PyList::empty(py);
    for arg in command.get_arguments() {
        if let Some(long) = arg.get_long() {
            let help = arg.get_help().map(ToString::to_string).unwrap_or_default();
            list.append((long.replace('-', "_"), help))?;
        }
    }
    Ok(list)
}

/// The extension module.
#[pymodule]
fn _flocktune(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("OptionsError", py.get_type::<OptionsError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add_class::<PyRun>()?;
    m.add_class::<PyVerification>()?;
    m.add_class::<PyBlob>()?;
    m.add_class::<PyOptimization>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(options_of, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
