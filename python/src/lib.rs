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

use clap::Parser;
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
fn words(options: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    use clap::CommandFactory;
    let mut words = Vec::new();
    let Some(options) = options else { return Ok(words) };
    let py = options.py();
    let command = SimulateOptions::command();
    let fspath = py.import("os")?.getattr("fspath")?;
    let index = py.import("operator")?.getattr("index")?;
    let numpy_bool = py.import("numpy").and_then(|np| np.getattr("bool_")).ok();
    for (key, value) in options.iter() {
        let key: String = key.extract()?;
        if key == "gains" && value.is_instance_of::<PyDict>() {
            continue;
        }
        let arg = command
            .get_arguments()
            .find(|a| a.get_long().is_some_and(|long| long.replace('-', "_") == key && !key.contains('-')))
            .ok_or_else(|| {
                PyTypeError::new_err(format!("simulate() got an unexpected keyword argument '{key}'"))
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
        let text = if is_bool {
            return Err(PyTypeError::new_err(format!("{key} takes a value, not True or False")));
        } else if value.is_instance_of::<PyString>() {
            value.extract::<String>()?
        } else if value.hasattr("__fspath__")? {
            fspath.call1((&value,))?.extract::<String>()?
        } else if let Ok(whole) = index.call1((&value,)) {
            whole.str()?.extract::<String>()?
        } else if let Ok(real) = value.extract::<f64>() {
            format!("{real:?}")
        } else {
            return Err(PyTypeError::new_err(format!(
                "{key}: expected a number, a string, a path or a bool, not {}",
                value.get_type().name()?
            )));
        };
        words.push(format!("{flag}={text}"));
    }
    Ok(words)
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
fn parse_options(words: &[String]) -> PyResult<SimulateOptions> {
    SimulateOptions::try_parse_from(words).map_err(|e| {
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
    WATCHING.with(|w| w.set(true));
    let watched = py.detach(|| {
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
    });
    WATCHING.with(|w| w.set(false));
    watched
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
    if WATCHING.with(std::cell::Cell::get) {
        return Err(PyRuntimeError::new_err(
            "flocktune.simulate cannot run inside a progress callback of another run",
        ));
    }
    if let Some(progress) = &progress {
        if !progress.bind(py).is_callable() {
            return Err(PyTypeError::new_err("progress must be callable as progress(step, steps)"));
        }
    }
    let words = words(options)?;
    let gains = given_gains(options)?;
    let mut options = parse_options(&words)?;
    if let Some(gains) = gains {
        options.run.gains = Some(GainSource::Values(gains));
    }
    let built = build_spec(&options.run).map_err(|e| options_error(&e))?;
    let warn = py.import("warnings")?.getattr("warn")?;
    for note in &built.notes {
        let category = match note.level {
            NoteLevel::Warning => py.get_type::<PyUserWarning>(),
            _ => py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
        };
        // Level 2: the caller of the package's `simulate`.
        warn.call1((note.text.clone(), category, 2))?;
    }
    let spec = built.spec;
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

/// The command line's options of `simulate`, as keyword names, for the
/// package's documentation and checks.
#[pyfunction]
fn simulate_options(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    use clap::CommandFactory;
    let command = SimulateOptions::command();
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
    m.add_class::<PyRun>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_options, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
