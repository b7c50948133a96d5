//! ROS 2's parameter services for every node of the graph: `~/list_parameters`,
//! `~/get_parameters`, `~/get_parameter_types`, `~/describe_parameters`, `~/set_parameters`
//! and `~/set_parameters_atomically` (`rcl_interfaces/srv/*`), and `/parameter_events` on
//! every change, so `ros2 param list/get/set/describe` work on the robot.
//!
//! The values are the node's declared, validated [`Params`]. A parameter declared
//! [`ParamDecl::dynamic`] can be set while the node runs (same type and range checks as the
//! parameter file); the node picks the new values up with [`LiveParams::changed`]. Every
//! other parameter is described as `read_only` and a set is refused with the reason, as
//! rclcpp does for read-only parameters.
//!
//! The servers use the Enhanced (Fast DDS) layout; the workspace's ros2-client answers
//! rmw_cyclonedds clients on the same servers (third_party/ros2-client/FEEDING_PATCH.md).
//! They run on their own thread (`param-services`), polled every 50 ms.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{MessageTypeName, Name, Node, ServiceMapping, ServiceTypeName};

use crate::logging::RateLimiter;
use crate::params::{ParamDecl, ParamError, ParamValue, Params};

/// The ROS 2 type code of a value (`rcl_interfaces/msg/ParameterType`).
pub fn type_code(v: &ParamValue) -> u8 {
    match v {
        ParamValue::Bool(_) => raw::ParameterType::BOOL,
        ParamValue::Integer(_) => raw::ParameterType::INTEGER,
        ParamValue::Double(_) => raw::ParameterType::DOUBLE,
        ParamValue::String(_) => raw::ParameterType::STRING,
        ParamValue::BoolArray(_) => raw::ParameterType::BOOL_ARRAY,
        ParamValue::IntegerArray(_) => raw::ParameterType::INTEGER_ARRAY,
        ParamValue::DoubleArray(_) => raw::ParameterType::DOUBLE_ARRAY,
        ParamValue::StringArray(_) => raw::ParameterType::STRING_ARRAY,
    }
}

fn not_set() -> raw::ParameterValue {
    raw::ParameterValue {
        ptype: raw::ParameterType::NOT_SET,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: Vec::new(),
        bool_array: Vec::new(),
        int_array: Vec::new(),
        double_array: Vec::new(),
        string_array: Vec::new(),
    }
}

/// A value as `rcl_interfaces/msg/ParameterValue`.
pub fn to_raw(v: &ParamValue) -> raw::ParameterValue {
    let mut r = not_set();
    r.ptype = type_code(v);
    match v {
        ParamValue::Bool(b) => r.boolean_value = *b,
        ParamValue::Integer(i) => r.int_value = *i,
        ParamValue::Double(d) => r.double_value = *d,
        ParamValue::String(s) => r.string_value.clone_from(s),
        ParamValue::BoolArray(a) => r.bool_array.clone_from(a),
        ParamValue::IntegerArray(a) => r.int_array.clone_from(a),
        ParamValue::DoubleArray(a) => r.double_array.clone_from(a),
        ParamValue::StringArray(a) => r.string_array.clone_from(a),
    }
    r
}

/// A `ParameterValue` from a request as a value, or why it cannot be one.
pub fn from_raw(r: &raw::ParameterValue) -> Result<ParamValue, String> {
    Ok(match r.ptype {
        raw::ParameterType::BOOL => ParamValue::Bool(r.boolean_value),
        raw::ParameterType::INTEGER => ParamValue::Integer(r.int_value),
        raw::ParameterType::DOUBLE => ParamValue::Double(r.double_value),
        raw::ParameterType::STRING => ParamValue::String(r.string_value.clone()),
        raw::ParameterType::BOOL_ARRAY => ParamValue::BoolArray(r.bool_array.clone()),
        raw::ParameterType::INTEGER_ARRAY => ParamValue::IntegerArray(r.int_array.clone()),
        raw::ParameterType::DOUBLE_ARRAY => ParamValue::DoubleArray(r.double_array.clone()),
        raw::ParameterType::STRING_ARRAY => ParamValue::StringArray(r.string_array.clone()),
        raw::ParameterType::NOT_SET => {
            return Err("undeclaring a parameter (type NOT_SET) is not allowed".into())
        }
        raw::ParameterType::BYTE_ARRAY => {
            return Err("no parameter of this node is a byte array".into())
        }
        other => return Err(format!("unknown parameter type {other}")),
    })
}

/// The descriptor of a declared parameter.
pub fn descriptor(d: &ParamDecl) -> raw::ParameterDescriptor {
    let (mut floating_point_range, mut integer_range) = (Vec::new(), Vec::new());
    if let Some((lo, hi)) = d.range {
        match d.default {
            ParamValue::Integer(_) | ParamValue::IntegerArray(_) => {
                integer_range.push(raw::IntegerRange {
                    from_value: lo.ceil() as i64,
                    to_value: hi.floor() as i64,
                    step: 0,
                });
            }
            _ => floating_point_range.push(raw::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            }),
        }
    }
    raw::ParameterDescriptor {
        name: d.name.to_owned(),
        r#type: type_code(&d.default),
        description: d.description.to_owned(),
        additional_constraints: if d.dynamic {
            String::new()
        } else {
            "read at start only: set it in the parameter file or with -p".into()
        },
        read_only: !d.dynamic,
        dynamic_typing: false,
        floating_point_range,
        integer_range,
    }
}

/// A node's parameters as its services see them: the values, and a count of changes.
#[derive(Debug)]
struct LiveState {
    params: Params,
    generation: u64,
}

/// A handle on a running node's parameters, shared with its parameter services.
#[derive(Debug, Clone)]
pub struct LiveParams {
    state: Arc<Mutex<LiveState>>,
    seen: u64,
}

impl LiveParams {
    /// The node's parameters as it starts with them.
    pub fn new(params: Params) -> Self {
        Self {
            state: Arc::new(Mutex::new(LiveState {
                params,
                generation: 0,
            })),
            seen: 0,
        }
    }

    fn lock(&self) -> MutexGuard<'_, LiveState> {
        // A poisoned lock means a panic while holding it: the values are still whole
        // (every change is made on a copy and swapped in).
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// The current values.
    pub fn current(&self) -> Params {
        self.lock().params.clone()
    }

    /// The values, if a set changed them since this handle last looked.
    pub fn changed(&mut self) -> Option<Params> {
        let st = self.lock();
        if st.generation == self.seen {
            return None;
        }
        let p = st.params.clone();
        let g = st.generation;
        drop(st);
        self.seen = g;
        Some(p)
    }

    /// `list_parameters`: the names under `prefixes` (all if empty) at most `depth` levels
    /// deep (0: any), and the prefixes of the listed names, as rclcpp lists them.
    pub fn list(&self, prefixes: &[String], depth: u64) -> rcl::ListParametersResult {
        let st = self.lock();
        let mut names = Vec::new();
        let mut found_prefixes: Vec<String> = Vec::new();
        for name in st.params.all().keys() {
            let dots = name.matches('.').count() as u64;
            let within = if prefixes.is_empty() {
                depth == 0 || dots < depth
            } else {
                prefixes.iter().any(|p| {
                    if name == p {
                        return true;
                    }
                    let Some(rest) = name.strip_prefix(&format!("{p}.")) else {
                        return false;
                    };
                    depth == 0 || (rest.matches('.').count() as u64) < depth
                })
            };
            if !within {
                continue;
            }
            names.push(name.clone());
            if let Some((prefix, _)) = name.rsplit_once('.') {
                if !found_prefixes.iter().any(|p| p == prefix) {
                    found_prefixes.push(prefix.to_owned());
                }
            }
        }
        rcl::ListParametersResult {
            names,
            prefixes: found_prefixes,
        }
    }

    /// `get_parameters`: each value, NOT_SET for a name the node does not declare; a
    /// secret's value is never given (an empty string of its type).
    pub fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        let st = self.lock();
        names
            .iter()
            .map(|n| {
                if st.params.decls().iter().any(|d| d.name == n && d.secret) {
                    return to_raw(&ParamValue::String(String::new()));
                }
                st.params.all().get(n).map_or_else(not_set, to_raw)
            })
            .collect()
    }

    /// `get_parameter_types`.
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        let st = self.lock();
        names
            .iter()
            .map(|n| {
                st.params
                    .all()
                    .get(n)
                    .map_or(raw::ParameterType::NOT_SET, type_code)
            })
            .collect()
    }

    /// `describe_parameters`: a NOT_SET descriptor for a name the node does not declare.
    pub fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        let st = self.lock();
        names
            .iter()
            .map(|n| match st.params.decls().iter().find(|d| d.name == n) {
                Some(d) => descriptor(d),
                None => raw::ParameterDescriptor {
                    name: n.clone(),
                    r#type: raw::ParameterType::NOT_SET,
                    description: "not a parameter of this node".into(),
                    additional_constraints: String::new(),
                    read_only: true,
                    dynamic_typing: false,
                    floating_point_range: Vec::new(),
                    integer_range: Vec::new(),
                },
            })
            .collect()
    }

    /// `set_parameters`: each parameter on its own; the results, and the ones that changed.
    pub fn set(
        &self,
        request: &[raw::Parameter],
    ) -> (Vec<raw::SetParametersResult>, Vec<raw::Parameter>) {
        let mut st = self.lock();
        let mut params = st.params.clone();
        let mut changed = Vec::new();
        let results = request
            .iter()
            .map(|p| match apply(&mut params, p) {
                Ok(()) => {
                    changed.push(p.clone());
                    ok()
                }
                Err(reason) => refused(reason),
            })
            .collect();
        if !changed.is_empty() {
            st.params = params;
            st.generation += 1;
        }
        (results, changed)
    }

    /// `set_parameters_atomically`: all or none.
    pub fn set_atomically(
        &self,
        request: &[raw::Parameter],
    ) -> (raw::SetParametersResult, Vec<raw::Parameter>) {
        let mut st = self.lock();
        let mut params = st.params.clone();
        for p in request {
            if let Err(reason) = apply(&mut params, p) {
                return (refused(reason), Vec::new());
            }
        }
        if !request.is_empty() {
            st.params = params;
            st.generation += 1;
        }
        (ok(), request.to_vec())
    }
}

fn ok() -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: true,
        reason: String::new(),
    }
}

fn refused(reason: String) -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: false,
        reason,
    }
}

fn apply(params: &mut Params, p: &raw::Parameter) -> Result<(), String> {
    let v = from_raw(&p.value).map_err(|why| format!("parameter '{}': {why}", p.name))?;
    params
        .set(&p.name, v)
        .map_err(|e: ParamError| e.to_string())
}

/// The six services and the event publisher, served on the `param-services` thread.
pub(crate) struct ParamServices {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

type Srv<Req, Resp> = ros2_client::Server<Req, Resp>;

struct Servers {
    list: Srv<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    get: Srv<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Srv<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    describe: Srv<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    set: Srv<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Srv<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    events: ros2_client::Publisher<raw::ParameterEvent>,
}

impl ParamServices {
    /// Creates the services of `node` (fully qualified name `fqn`) and starts serving.
    pub(crate) fn start(node: &mut Node, fqn: &str, live: LiveParams) -> Result<Self, String> {
        let qos = crate::qos::reliable(10);
        let server = |what: &str, ty: &str| -> Result<(Name, ServiceTypeName), String> {
            let name =
                Name::new(fqn, what).map_err(|e| format!("service name {fqn}/{what}: {e:?}"))?;
            Ok((name, ServiceTypeName::new("rcl_interfaces", ty)))
        };
        macro_rules! srv {
            ($what:literal, $ty:literal) => {{
                let (name, ty) = server($what, $ty)?;
                node.create_server(
                    ServiceMapping::Enhanced,
                    &name,
                    &ty,
                    qos.clone(),
                    qos.clone(),
                )
                .map_err(|e| format!("service {fqn}/{}: {e:?}", $what))?
            }};
        }
        let list = srv!("list_parameters", "ListParameters");
        let get = srv!("get_parameters", "GetParameters");
        let types = srv!("get_parameter_types", "GetParameterTypes");
        let describe = srv!("describe_parameters", "DescribeParameters");
        let set = srv!("set_parameters", "SetParameters");
        let set_atomically = srv!("set_parameters_atomically", "SetParametersAtomically");
        // ROS 2's parameter-event QoS: reliable, volatile (depth kept small here).
        let events_qos = crate::qos::reliable(10);
        let topic = node
            .create_topic(
                &Name::new("/", "parameter_events").map_err(|e| format!("{e:?}"))?,
                MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
                &events_qos,
            )
            .map_err(|e| format!("topic /parameter_events: {e:?}"))?;
        let events = node
            .create_publisher(&topic, Some(events_qos))
            .map_err(|e| format!("publisher /parameter_events: {e:?}"))?;
        let servers = Servers {
            list,
            get,
            types,
            describe,
            set,
            set_atomically,
            events,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let fqn = fqn.to_owned();
        let thread = std::thread::Builder::new()
            .name("param-services".into())
            .spawn(move || serve(&servers, &live, &fqn, &flag))
            .map_err(|e| format!("param-services thread: {e}"))?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for ParamServices {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(s: &Servers, live: &LiveParams, fqn: &str, stop: &AtomicBool) {
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    macro_rules! each {
        ($server:expr, $what:literal, |$req:ident| $answer:expr) => {
            loop {
                match $server.receive_request() {
                    Ok(Some((rid, $req))) => {
                        let resp = $answer;
                        if let Err(e) = $server.send_response(rid, resp) {
                            limiter
                                .warn($what, format_args!("{fqn}/{}: cannot answer: {e:?}", $what));
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        limiter.warn(
                            $what,
                            format_args!("{fqn}/{}: request does not decode: {e:?}", $what),
                        );
                        break;
                    }
                }
            }
        };
    }
    while !stop.load(Ordering::Relaxed) {
        each!(s.list, "list_parameters", |req| {
            rcl::ListParametersResponse {
                result: live.list(&req.prefixes, req.depth),
            }
        });
        each!(s.get, "get_parameters", |req| rcl::GetParametersResponse {
            values: live.get(&req.names),
        });
        each!(s.types, "get_parameter_types", |req| {
            rcl::GetParameterTypesResponse {
                values: live.types(&req.names),
            }
        });
        each!(s.describe, "describe_parameters", |req| {
            rcl::DescribeParametersResponse {
                values: live.describe(&req.names),
            }
        });
        each!(s.set, "set_parameters", |req| {
            let (results, changed) = live.set(&req.parameter);
            announce(s, fqn, changed, &mut limiter);
            rcl::SetParametersResponse { results }
        });
        each!(s.set_atomically, "set_parameters_atomically", |req| {
            let (result, changed) = live.set_atomically(&req.parameter);
            announce(s, fqn, changed, &mut limiter);
            rcl::SetParametersAtomicallyResponse { result }
        });
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn announce(s: &Servers, fqn: &str, changed: Vec<raw::Parameter>, limiter: &mut RateLimiter) {
    if changed.is_empty() {
        return;
    }
    for p in &changed {
        log::info!(target: "feeding", "parameter {} set to {:?} (set_parameters)", p.name,
            from_raw(&p.value).map(|v| v.to_string()).unwrap_or_default());
    }
    let event = raw::ParameterEvent {
        stamp: ros2_client::builtin_interfaces::Time::now(),
        node: fqn.to_owned(),
        new_parameters: Vec::new(),
        changed_parameters: changed,
        deleted_parameters: Vec::new(),
    };
    if let Err(e) = s.events.publish(event) {
        limiter.warn(
            "parameter_events",
            format_args!("{fqn}: /parameter_events: {e:?}"),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn live() -> LiveParams {
        let decls = vec![
            ParamDecl::new("rate_hz", ParamValue::Double(30.0), "rate")
                .range(1.0, 100.0)
                .dynamic(),
            ParamDecl::new("model_path", ParamValue::String("m.onnx".into()), "model"),
            ParamDecl::new("limits.force_n", ParamValue::Double(8.0), "force").dynamic(),
            ParamDecl::new("limits.deep.x", ParamValue::Integer(1), "x").range(0.0, 9.0),
            ParamDecl::new("token", ParamValue::String("s3cret".into()), "t").secret(),
        ];
        LiveParams::new(Params::resolve("/", "n", &decls, &[], &[]).unwrap())
    }

    fn param(name: &str, v: ParamValue) -> raw::Parameter {
        raw::Parameter {
            name: name.into(),
            value: to_raw(&v),
        }
    }

    #[test]
    fn lists_as_rclcpp_does() {
        let l = live();
        let all = l.list(&[], 0);
        assert_eq!(
            all.names,
            [
                "limits.deep.x",
                "limits.force_n",
                "model_path",
                "rate_hz",
                "token"
            ]
        );
        assert_eq!(all.prefixes, ["limits.deep", "limits"]);
        assert_eq!(l.list(&[], 1).names, ["model_path", "rate_hz", "token"]);
        assert_eq!(l.list(&["limits".into()], 1).names, ["limits.force_n"]);
        assert_eq!(
            l.list(&["limits".into()], 0).names,
            ["limits.deep.x", "limits.force_n"]
        );
    }

    #[test]
    fn gets_types_and_describes() {
        let l = live();
        let v = l.get(&["rate_hz".into(), "nope".into()]);
        assert_eq!(
            (v[0].ptype, v[0].double_value),
            (raw::ParameterType::DOUBLE, 30.0)
        );
        assert_eq!(v[1].ptype, raw::ParameterType::NOT_SET);
        let t = l.get(&["token".into()]);
        assert_eq!(t[0].string_value, "", "a secret is never given out");
        assert_eq!(
            l.types(&["model_path".into(), "nope".into()]),
            [raw::ParameterType::STRING, raw::ParameterType::NOT_SET]
        );
        let d = l.describe(&[
            "rate_hz".into(),
            "model_path".into(),
            "limits.deep.x".into(),
        ]);
        assert!(!d[0].read_only && d[1].read_only);
        assert_eq!(d[0].floating_point_range[0].to_value, 100.0);
        assert_eq!(d[2].integer_range[0].to_value, 9);
    }

    #[test]
    fn sets_dynamic_parameters_and_refuses_the_rest_with_a_reason() {
        let mut l = live();
        assert!(l.changed().is_none());
        let (r, changed) = l.set(&[
            param("rate_hz", ParamValue::Integer(50)),
            param("model_path", ParamValue::String("other.onnx".into())),
            param("rate_hz_typo", ParamValue::Double(1.0)),
            param("limits.force_n", ParamValue::String("high".into())),
        ]);
        assert!(r[0].successful, "{}", r[0].reason);
        assert!(
            !r[1].successful && r[1].reason.contains("read-only"),
            "{}",
            r[1].reason
        );
        assert!(
            !r[2].successful && r[2].reason.contains("not a parameter"),
            "{}",
            r[2].reason
        );
        assert!(
            !r[3].successful && r[3].reason.contains("expected double"),
            "{}",
            r[3].reason
        );
        assert_eq!(changed.len(), 1);
        let p = l.changed().expect("a change");
        assert_eq!(p.f64("rate_hz").unwrap(), 50.0);
        assert_eq!(p.string("model_path").unwrap(), "m.onnx");
        assert!(l.changed().is_none());
        let (r, _) = l.set(&[param("rate_hz", ParamValue::Double(f64::NAN))]);
        assert!(
            !r[0].successful && r[0].reason.contains("outside"),
            "{}",
            r[0].reason
        );
        let (r, _) = l.set(&[raw::Parameter {
            name: "rate_hz".into(),
            value: not_set(),
        }]);
        assert!(!r[0].successful && r[0].reason.contains("NOT_SET"));
        assert!(l.changed().is_none(), "refused sets change nothing");
    }

    #[test]
    fn atomic_set_is_all_or_nothing() {
        let mut l = live();
        let (r, changed) = l.set_atomically(&[
            param("rate_hz", ParamValue::Double(10.0)),
            param("limits.force_n", ParamValue::Double(f64::NEG_INFINITY)),
        ]);
        assert!(!r.successful && changed.is_empty(), "{}", r.reason);
        assert!(l.changed().is_none());
        assert_eq!(l.current().f64("rate_hz").unwrap(), 30.0);
        let (r, changed) = l.set_atomically(&[
            param("rate_hz", ParamValue::Double(10.0)),
            param("limits.force_n", ParamValue::Double(5.0)),
        ]);
        assert!(r.successful && changed.len() == 2);
        assert_eq!(l.changed().unwrap().f64("limits.force_n").unwrap(), 5.0);
    }
}
