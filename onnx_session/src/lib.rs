//! ONNX Runtime plumbing that every model node needs (`feeding-detection`, `feeding-spanet`):
//! finding the runtime library ([`runtime`]), the one environment a process may have, and
//! sessions built with full graph optimisation and a thread count, with errors that name
//! the model and the library.

pub mod card;
pub mod runtime;

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::{TensorElementType, ValueType};

pub use runtime::RuntimeNotFound;

/// Why a model cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The runtime library was not found.
    #[error(transparent)]
    RuntimeNotFound(#[from] RuntimeNotFound),
    /// The runtime library did not load.
    #[error("ONNX Runtime library {path}: {why}")]
    Runtime {
        /// The library.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// The model file does not exist.
    #[error("model file {0} does not exist")]
    ModelMissing(PathBuf),
    /// ONNX Runtime refused the model (not ONNX, unsupported operators, ...).
    #[error("model {path} cannot be loaded (is it an ONNX model?): {why}")]
    Model {
        /// The model.
        path: PathBuf,
        /// Why.
        why: String,
    },
}

/// A loaded model.
pub struct LoadedModel {
    /// The session.
    pub session: Session,
    /// The runtime library in use.
    pub runtime_path: PathBuf,
}

/// The process's ONNX Runtime environment (ONNX Runtime allows one per process, and its
/// library is loaded once): made on first use from `path`; later calls must ask for the
/// same library.
fn environment(path: &Path) -> Result<ort::environment::Environment, LoadError> {
    static ENV: Mutex<Option<(PathBuf, ort::environment::Environment)>> = Mutex::new(None);
    let rt_err = |why: String| LoadError::Runtime {
        path: path.to_owned(),
        why,
    };
    let mut guard = ENV
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((loaded, env)) = guard.as_ref() {
        if loaded != path {
            return Err(rt_err(format!(
                "this process already uses ONNX Runtime from {}; only one library can be loaded",
                loaded.display()
            )));
        }
        return Ok(env.clone());
    }
    let env = ort::init_from(path)
        .map_err(|e| rt_err(e.to_string()))?
        .with_name("feeding")
        .build()
        .map_err(|e| rt_err(e.to_string()))?;
    *guard = Some((path.to_owned(), env.clone()));
    Ok(env)
}

/// Loads `model` with the runtime found from `runtime_override` (a parameter), then
/// `ORT_DYLIB_PATH`, then the repo's `.venv`; `threads` intra-op threads (0: ONNX
/// Runtime's default).
pub fn load_model(
    model: &Path,
    runtime_override: Option<&Path>,
    threads: usize,
) -> Result<LoadedModel, LoadError> {
    if !model.is_file() {
        return Err(LoadError::ModelMissing(model.to_owned()));
    }
    let env_path = std::env::var("ORT_DYLIB_PATH").ok();
    let runtime_path = runtime::find_runtime(
        runtime_override,
        env_path.as_deref(),
        &runtime::default_roots(),
    )?;
    let env = environment(&runtime_path)?;
    let model_err = |why: String| LoadError::Model {
        path: model.to_owned(),
        why,
    };
    let mut builder = Session::builder(&env)
        .map_err(|e| model_err(e.to_string()))?
        .with_optimization_level(GraphOptimizationLevel::All)
        .map_err(|e| model_err(e.to_string()))?;
    if threads > 0 {
        builder = builder
            .with_intra_threads(threads)
            .map_err(|e| model_err(e.to_string()))?
            .with_intra_op_spinning(false)
            .map_err(|e| model_err(e.to_string()))?;
    }
    let session = builder
        .commit_from_file(model)
        .map_err(|e| model_err(e.to_string()))?;
    Ok(LoadedModel {
        session,
        runtime_path,
    })
}

/// Element type and shape (-1: dynamic) of a tensor input or output.
pub fn tensor_type(v: &ValueType) -> Option<(TensorElementType, Vec<i64>)> {
    match v {
        ValueType::Tensor { ty, shape, .. } => Some((*ty, shape.to_vec())),
        _ => None,
    }
}

/// The model's input `name` as (element type, shape), or a message listing the inputs.
pub fn input_type(session: &Session, name: &str) -> Result<(TensorElementType, Vec<i64>), String> {
    let input = session
        .inputs()
        .iter()
        .find(|i| i.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
            format!("the card's input {name:?} is not among the model's inputs {names:?}")
        })?;
    tensor_type(input.dtype()).ok_or_else(|| format!("input {name:?} is not a tensor"))
}

/// The model's output `name` as (element type, shape), or a message listing the outputs.
pub fn output_type(session: &Session, name: &str) -> Result<(TensorElementType, Vec<i64>), String> {
    let output = session
        .outputs()
        .iter()
        .find(|o| o.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
            format!("the card's output {name:?} is not among the model's outputs {names:?}")
        })?;
    tensor_type(output.dtype()).ok_or_else(|| format!("output {name:?} is not a tensor"))
}
