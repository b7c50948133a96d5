//! The DDS side of a node: the participant (domain from `ROS_DOMAIN_ID`, localhost-only
//! when `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` or `ROS_LOCALHOST_ONLY=1`), the ROS 2
//! node with `/rosout`, names resolved through the namespace and `-r` remappings, and
//! typed publishers and subscriptions with explicit QoS.

use std::path::PathBuf;

use feeding_msgs::RosMessage;
use ros2_client::{
    dds::{Context, Node, Publisher, Subscription},
    MessageTypeName, Name, NodeName, NodeOptions,
};
use rustdds::DomainParticipantBuilder;
use serde::{de::DeserializeOwned, Serialize};

use crate::args::{self, ArgsError, RosArgs};
use crate::params::{ParamDecl, ParamError, Params};
use crate::qos::QosProfile;
use crate::security::{self, SecurityEnv, SecurityError, SecurityPlan};

/// Why a node could not start (or a topic could not be made).
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    /// Bad `--ros-args`.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// A bad parameter.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// `ROS_DOMAIN_ID` is not 0..=232.
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id (0..232)")]
    DomainId(String),
    /// A node, namespace or topic name ROS 2 does not allow.
    #[error("invalid ROS name {name:?}: {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The security options are wrong or the enclave is incomplete.
    #[error("security: {0}")]
    Security(#[from] SecurityError),
    /// DDS refused to create something.
    #[error("DDS: {0}")]
    Dds(String),
    /// `--help` was asked for: the text to print.
    #[error("{0}")]
    Help(String),
}

impl ShellError {
    /// The process exit code for this error: 0 for help, 2 for bad configuration, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Help(_) => 0,
            Self::Args(_)
            | Self::Params(_)
            | Self::DomainId(_)
            | Self::Name { .. }
            | Self::Security(_) => 2,
            Self::Dds(_) => 1,
        }
    }
}

/// The environment variables the shell reads, so tests can pass their own.
#[derive(Debug, Clone, Default)]
pub struct Env {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: Option<String>,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    pub discovery_range: Option<String>,
    /// `ROS_LOCALHOST_ONLY`.
    pub localhost_only: Option<String>,
    /// The `ROS_SECURITY_*` variables.
    pub security: SecurityEnv,
}

impl Env {
    /// From the process environment.
    pub fn from_process() -> Self {
        Self {
            domain_id: std::env::var("ROS_DOMAIN_ID").ok(),
            discovery_range: std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok(),
            localhost_only: std::env::var("ROS_LOCALHOST_ONLY").ok(),
            security: SecurityEnv::from_process(),
        }
    }

    /// The domain id: unset or empty is 0, as in ROS 2.
    pub fn domain(&self) -> Result<u16, ShellError> {
        match self.domain_id.as_deref().map(str::trim) {
            None | Some("") => Ok(0),
            Some(s) => match s.parse::<u16>() {
                Ok(d) if d <= 232 => Ok(d),
                _ => Err(ShellError::DomainId(s.to_owned())),
            },
        }
    }

    /// Whether discovery is limited to this host.
    pub fn localhost_only(&self) -> bool {
        self.discovery_range
            .as_deref()
            .is_some_and(|r| r.eq_ignore_ascii_case("LOCALHOST"))
            || self.localhost_only.as_deref() == Some("1")
    }
}

/// Name and parameters of a node, resolved from the command line, before any DDS exists.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// The node's name (after `__node:=`).
    pub name: String,
    /// Its namespace, absolute (after `__ns:=`).
    pub namespace: String,
    /// Resolved parameters.
    pub params: Params,
    /// The ROS part of the command line.
    pub ros_args: RosArgs,
    /// The program's own arguments.
    pub own_args: Vec<String>,
}

impl NodeConfig {
    /// Parses `argv` (without the program name) for a node called `default_name`.
    pub fn from_args(
        default_name: &str,
        decls: &[ParamDecl],
        argv: &[String],
    ) -> Result<Self, ShellError> {
        let (own_args, ros_args) = args::split(argv)?;
        if own_args.iter().any(|a| a == "--help" || a == "-h") {
            return Err(ShellError::Help(help_text(default_name, decls)));
        }
        Self::from_parts(default_name, decls, ros_args, own_args)
    }

    /// From an already split command line (for programs with their own argument parser).
    pub fn from_parts(
        default_name: &str,
        decls: &[ParamDecl],
        ros_args: RosArgs,
        own_args: Vec<String>,
    ) -> Result<Self, ShellError> {
        let name = ros_args
            .node_name
            .clone()
            .unwrap_or_else(|| default_name.to_owned());
        let namespace = match ros_args.namespace.as_deref() {
            None | Some("") | Some("/") => "/".to_owned(),
            Some(ns) if ns.starts_with('/') => ns.trim_end_matches('/').to_owned(),
            Some(ns) => format!("/{}", ns.trim_end_matches('/')),
        };
        NodeName::new(&namespace, &name).map_err(|e| ShellError::Name {
            name: format!("{namespace}/{name}"),
            reason: format!("{e:?}"),
        })?;
        let files: Vec<PathBuf> = ros_args.params_files.clone();
        // Every ROS 2 node has `use_sim_time`; a node that does not declare it stamps its
        // output with its inputs' stamps and reads no clock, so it is read-only here.
        let mut decls = decls.to_vec();
        if !decls.iter().any(|d| d.name == "use_sim_time") {
            decls.push(ParamDecl::new(
                "use_sim_time",
                crate::ParamValue::Bool(false),
                "ROS 2's standard parameter; this node stamps its output with its inputs' \
                 stamps and reads no clock",
            ));
        }
        let params = Params::resolve(&namespace, &name, &decls, &files, &ros_args.params)?;
        Ok(Self {
            name,
            namespace,
            params,
            ros_args,
            own_args,
        })
    }

    /// Resolves a topic name as the code uses it to the name on the wire: relative
    /// names go under the namespace, `~/x` under the node, then `-r` rules apply.
    pub fn resolve_topic(&self, name: &str) -> String {
        let expanded = self.expand(name);
        for r in &self.ros_args.remaps {
            if r.node.as_deref().is_some_and(|n| n != self.name) {
                continue;
            }
            if self.expand(&r.from) == expanded {
                return self.expand(&r.to);
            }
        }
        expanded
    }

    fn expand(&self, name: &str) -> String {
        let ns = if self.namespace == "/" {
            ""
        } else {
            self.namespace.as_str()
        };
        if let Some(rest) = name.strip_prefix("~/") {
            format!("{ns}/{}/{rest}", self.name)
        } else if name.starts_with('/') {
            name.to_owned()
        } else {
            format!("{ns}/{name}")
        }
    }
}

fn help_text(node: &str, decls: &[ParamDecl]) -> String {
    let mut s = format!(
        "{node}: a node of the feeding graph.\n\nUsage: {node} [--ros-args [-p NAME:=VALUE]... [--params-file FILE]... [-r FROM:=TO]... [-r __ns:=/NS] [-r __node:=NAME]]\n\nParameters:\n"
    );
    for d in decls {
        let range = d
            .range
            .map(|(a, b)| format!(" [{a}, {b}]"))
            .unwrap_or_default();
        s.push_str(&format!(
            "  {:<28} {} (default {}){range}: {}\n",
            d.name,
            d.default.type_name(),
            d.default,
            d.description
        ));
    }
    s
}

/// A running node: its configuration, DDS context and ROS 2 node.
pub struct NodeShell {
    /// Name, namespace, parameters.
    pub config: NodeConfig,
    /// The ROS 2 node.
    pub node: Node,
    context: Context,
    housekeeping: Option<Housekeeping>,
    live: crate::param_services::LiveParams,
    param_services: Option<crate::param_services::ParamServices>,
}

/// The node's DDS housekeeping, one named thread holding the context:
///
/// - It takes the participant's discovery events as they come (logged at debug level).
///   RustDDS queues every discovery event (a participant, reader, writer or topic found or
///   lost, each with its full description) for a status listener, up to 2048 of them, and
///   ros2-client reads them only in its spinner, which the nodes do not run. Unread, they
///   stay in memory: a freshly started action selector held 0.7 MB less with this drain
///   (18.1 against 18.8 MB).
/// - It publishes the participant's `ros_discovery_info` again every [`REPUBLISH_PERIOD`]
///   (ros2-client patch 0005): RustDDS does not always deliver the transient-local sample
///   from the writer's history to a reader that matches late, and `ros2 node list` would
///   then miss a running node for good.
struct Housekeeping {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// How often a node publishes its `ros_discovery_info` again.
const REPUBLISH_PERIOD: std::time::Duration = std::time::Duration::from_secs(5);

impl Housekeeping {
    fn start(context: Context) -> std::io::Result<Self> {
        use rustdds::StatusEvented;
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("dds-housekeeping".into())
            .spawn(move || {
                let participant = context.domain_participant();
                let listener = participant.status_listener();
                let mut last = std::time::Instant::now();
                while !flag.load(Ordering::Relaxed) {
                    while let Some(ev) = listener.try_recv_status() {
                        log::debug!(target: "feeding::dds", "{ev:?}");
                    }
                    if last.elapsed() >= REPUBLISH_PERIOD {
                        last = std::time::Instant::now();
                        context.republish_node_infos();
                    }
                    std::thread::sleep(std::time::Duration::from_millis(100));
                }
            })?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Housekeeping {
    fn drop(&mut self) {
        // It holds the context and the participant's listener: stop it first, so the
        // participant can go.
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for NodeShell {
    fn drop(&mut self) {
        self.housekeeping.take();
        self.param_services.take();
    }
}

impl NodeShell {
    /// Parses the process's command line, installs logging and creates the node.
    pub fn start(default_name: &str, decls: &[ParamDecl]) -> Result<Self, ShellError> {
        let argv: Vec<String> = std::env::args().skip(1).collect();
        let config = NodeConfig::from_args(default_name, decls, &argv)?;
        crate::logging::init(
            &config.name,
            config.ros_args.log_level.unwrap_or(log::LevelFilter::Info),
        );
        if !crate::memory::start() {
            log::debug!(target: "feeding", "allocator policy not set (not glibc)");
        }
        Self::with_config(config, &Env::from_process())
    }

    /// [`Self::start`] for a node's `main`: on `--help` prints the parameters and exits 0;
    /// on a configuration error prints it (prefixed with `program`) and exits with its code.
    pub fn start_or_exit(program: &str, default_name: &str, decls: &[ParamDecl]) -> Self {
        match Self::start(default_name, decls) {
            Ok(s) => s,
            Err(ShellError::Help(text)) => {
                println!("{text}");
                std::process::exit(0);
            }
            Err(e) => {
                eprintln!("{program}: {e}");
                std::process::exit(e.exit_code());
            }
        }
    }

    /// Creates the node from an already parsed configuration.
    pub fn with_config(config: NodeConfig, env: &Env) -> Result<Self, ShellError> {
        let domain = env.domain()?;
        // RustDDS asks for 8 MiB socket buffers by default: room for several 640x480 frames.
        let mut builder = DomainParticipantBuilder::new(domain);
        if env.localhost_only() {
            builder = builder.with_only_networks([std::net::Ipv4Addr::LOCALHOST]);
        }
        let secure = match security::plan(&env.security, config.ros_args.enclave.as_deref())? {
            SecurityPlan::Off => None,
            SecurityPlan::PermissiveWithout(why) => {
                log::warn!(target: "feeding", "ROS_SECURITY_ENABLE=true but running WITHOUT security (ROS_SECURITY_STRATEGY is Permissive): {why}");
                None
            }
            SecurityPlan::Enclave { name, dir } => {
                // SROS2 keys are not encrypted: no password.
                builder = builder.builtin_security(
                    rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                        &dir,
                        String::new(),
                    ),
                );
                Some(name)
            }
        };
        let participant = builder.build().map_err(|e| match &secure {
            Some(enclave) => ShellError::Dds(format!(
                "secure participant (enclave {enclave}) refused: {e:?}"
            )),
            None => ShellError::Dds(format!("participant: {e:?}")),
        })?;
        let context = Context::from_domain_participant(participant)
            .map_err(|e| ShellError::Dds(format!("context: {e:?}")))?;
        let node_name =
            NodeName::new(&config.namespace, &config.name).map_err(|e| ShellError::Name {
                name: config.name.clone(),
                reason: format!("{e:?}"),
            })?;
        let options = NodeOptions::new()
            .enable_rosout(true)
            .start_parameter_services(false);
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| ShellError::Dds(format!("node: {e:?}")))?;
        crate::logging::attach_rosout(node.logging_handle(), config.name.clone());
        let live = crate::param_services::LiveParams::new(config.params.clone());
        let fqn = node.fully_qualified_name();
        // Without them the node still works (a secured enclave may not be granted them):
        // `ros2 param` just does not see it.
        let param_services = match crate::param_services::ParamServices::start(
            &mut node,
            &fqn,
            live.clone(),
        ) {
            Ok(s) => Some(s),
            Err(e) => {
                log::warn!(target: "feeding", "no parameter services ({e}): ros2 param will not see this node");
                None
            }
        };
        log::info!(target: "feeding", "node {} started on ROS domain {domain}{}{}", node.fully_qualified_name(),
            if env.localhost_only() { " (localhost only)" } else { "" },
            secure.map(|e| format!(", secure (enclave {e})")).unwrap_or_default());
        let housekeeping = Housekeeping::start(context.clone())
            .map_err(|e| ShellError::Dds(format!("housekeeping thread: {e}")))?;
        Ok(Self {
            config,
            node,
            context,
            housekeeping: Some(housekeeping),
            live,
            param_services,
        })
    }

    /// The parameters, if a `set_parameters` request changed a dynamic one since the last
    /// call (they are also in `config.params` then). Call it from the node's loop.
    pub fn params_changed(&mut self) -> Option<Params> {
        let p = self.live.changed()?;
        self.config.params = p.clone();
        Some(p)
    }

    /// A handle on the live parameters, for a thread of the node other than its loop.
    pub fn live_params(&self) -> crate::param_services::LiveParams {
        self.live.clone()
    }

    /// The DDS context (for raw topics).
    pub fn context(&self) -> &Context {
        &self.context
    }

    fn topic<T: RosMessage>(
        &mut self,
        name: &str,
        qos: &QosProfile,
        max_samples: Option<usize>,
    ) -> Result<(ros2_client::dds::rustdds::Topic, String), ShellError> {
        let resolved = self.config.resolve_topic(name);
        let ros_name = Name::parse(&resolved).map_err(|e| ShellError::Name {
            name: resolved.clone(),
            reason: format!("{e:?}"),
        })?;
        let (pkg, ty) = split_type(T::TYPE_NAME);
        let node_name = NodeName::new(&self.config.namespace, &self.config.name).map_err(|e| {
            ShellError::Name {
                name: self.config.name.clone(),
                reason: format!("{e:?}"),
            }
        })?;
        // The topic (not only the endpoint) carries the QoS, with the resource limits
        // ros2-client's profiles cannot express; the endpoint made on it inherits them.
        let topic = self
            .context
            .domain_participant()
            .create_topic(
                ros_name.to_dds_name("rt", &node_name, ""),
                MessageTypeName::new(pkg, ty).dds_msg_type(),
                &crate::qos::to_dds(qos, max_samples),
                rustdds::TopicKind::NoKey,
            )
            .map_err(|e| ShellError::Dds(format!("topic {resolved}: {e:?}")))?;
        Ok((topic, resolved))
    }

    /// A publisher of `T` on `name` (resolved through namespace and remappings).
    pub fn publisher<T: RosMessage + Serialize>(
        &mut self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<Publisher<T>, ShellError> {
        self.make_publisher(name, qos, None)
    }

    /// A publisher of large samples (images, RGB-D frames) that keeps at most
    /// `max_samples` of them for slow reliable subscribers; past that a write waits for
    /// them (at most [`crate::qos::MAX_BLOCKING`]) and then fails, and the node counts it.
    /// Unbounded, RustDDS kept every frame a slow subscriber had not acknowledged
    /// ([`crate::qos::to_dds`]).
    pub fn publisher_bounded<T: RosMessage + Serialize>(
        &mut self,
        name: &str,
        qos: &QosProfile,
        max_samples: usize,
    ) -> Result<Publisher<T>, ShellError> {
        self.make_publisher(name, qos, Some(max_samples))
    }

    fn make_publisher<T: RosMessage + Serialize>(
        &mut self,
        name: &str,
        qos: &QosProfile,
        max_samples: Option<usize>,
    ) -> Result<Publisher<T>, ShellError> {
        let (topic, resolved) = self.topic::<T>(name, qos, max_samples)?;
        log::debug!(target: "feeding", "publishing {} on {resolved}", T::TYPE_NAME);
        self.node
            .create_publisher(&topic, Some(qos.clone()))
            .map_err(|e| ShellError::Dds(format!("publisher {resolved}: {e:?}")))
    }

    /// A subscription to `T` on `name` (resolved through namespace and remappings).
    pub fn subscription<T: RosMessage + DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<Subscription<T>, ShellError> {
        // A reader's cache: at most its depth (the depth of its keep-last history).
        let (topic, resolved) = self.topic::<T>(name, qos, crate::qos::depth(qos))?;
        log::debug!(target: "feeding", "subscribing to {} on {resolved}", T::TYPE_NAME);
        self.node
            .create_subscription(&topic, Some(qos.clone()))
            .map_err(|e| ShellError::Dds(format!("subscription {resolved}: {e:?}")))
    }
}

/// A service request or response as ros2-client carries it (ros2-client asks for its own
/// `Message` trait, which the message crate does not depend on): the message itself on the
/// wire (`serde(transparent)`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: Serialize + DeserializeOwned> ros2_client::Message for Wire<T> {}

impl NodeShell {
    /// A service server for `srv_type` (`pkg/srv/Name`) on `name` (resolved through the
    /// namespace and remappings), with ROS 2's service QoS (reliable, volatile, keep last
    /// 10) and the Enhanced (Fast DDS) request/reply mapping ros2-client speaks.
    pub fn server<Req, Resp>(
        &mut self,
        name: &str,
        srv_type: &str,
    ) -> Result<ros2_client::Server<Wire<Req>, Wire<Resp>>, ShellError>
    where
        Req: Serialize + DeserializeOwned + Clone + 'static,
        Resp: Serialize + DeserializeOwned + 'static,
    {
        let (ros_name, resolved, ty, qos) = self.service_parts(name, srv_type)?;
        self.node
            .create_server(
                ros2_client::ServiceMapping::Enhanced,
                &ros_name,
                &ty,
                qos.clone(),
                qos,
            )
            .map_err(|e| ShellError::Dds(format!("service server {resolved}: {e:?}")))
    }

    /// A service client for `srv_type` on `name`, as [`NodeShell::server`].
    pub fn client<Req, Resp>(
        &mut self,
        name: &str,
        srv_type: &str,
    ) -> Result<ros2_client::Client<Wire<Req>, Wire<Resp>>, ShellError>
    where
        Req: Serialize + DeserializeOwned + Clone + 'static,
        Resp: Serialize + DeserializeOwned + 'static,
    {
        let (ros_name, resolved, ty, qos) = self.service_parts(name, srv_type)?;
        self.node
            .create_client(
                ros2_client::ServiceMapping::Enhanced,
                &ros_name,
                &ty,
                qos.clone(),
                qos,
            )
            .map_err(|e| ShellError::Dds(format!("service client {resolved}: {e:?}")))
    }
}

/// An action server as ros2-client makes it, with `Wire`-wrapped goal, result, feedback.
pub type WireActionServer<G, R, F> = ros2_client::dds::ActionServer<Wire<G>, Wire<R>, Wire<F>>;
/// An action client, likewise.
pub type WireActionClient<G, R, F> = ros2_client::dds::ActionClient<Wire<G>, Wire<R>, Wire<F>>;

fn action_qos() -> (QosProfile, QosProfile, QosProfile) {
    // ROS 2's action defaults: services and feedback volatile; status transient-local.
    (
        crate::qos::reliable(10),
        crate::qos::reliable(10),
        crate::qos::latched(),
    )
}

impl NodeShell {
    /// A service's resolved name (ROS name and text), type and QoS (ROS 2's service QoS:
    /// reliable, volatile, keep last 10), for its server and its clients alike.
    fn service_parts(
        &self,
        name: &str,
        srv_type: &str,
    ) -> Result<(Name, String, ros2_client::ServiceTypeName, QosProfile), ShellError> {
        let (ros_name, resolved) = self.resolved_name(name)?;
        let (pkg, ty) = split_type(srv_type);
        Ok((
            ros_name,
            resolved,
            ros2_client::ServiceTypeName::new(pkg, ty),
            crate::qos::reliable(10),
        ))
    }

    /// `name` through the namespace and remappings, as a ROS name.
    fn resolved_name(&self, name: &str) -> Result<(Name, String), ShellError> {
        let resolved = self.config.resolve_topic(name);
        let ros_name = Name::parse(&resolved).map_err(|e| ShellError::Name {
            name: resolved.clone(),
            reason: format!("{e:?}"),
        })?;
        Ok((ros_name, resolved))
    }

    /// An action server for `action_type` (`pkg/action/Name`) on `name`, with ROS 2's
    /// action QoS and the Enhanced (Fast DDS) service mapping.
    pub fn action_server<G, R, F>(
        &mut self,
        name: &str,
        action_type: &str,
    ) -> Result<WireActionServer<G, R, F>, ShellError>
    where
        G: Serialize + DeserializeOwned + Clone + 'static,
        R: Serialize + DeserializeOwned + Clone + 'static,
        F: Serialize + DeserializeOwned + 'static,
    {
        let (ros_name, resolved) = self.resolved_name(name)?;
        let (pkg, ty) = split_type(action_type);
        let (service, feedback, status) = action_qos();
        self.node
            .create_action_server(
                ros2_client::ServiceMapping::Enhanced,
                &ros_name,
                &ros2_client::ActionTypeName::new(pkg, ty),
                ros2_client::action::ActionServerQosPolicies {
                    goal_service: service.clone(),
                    result_service: service.clone(),
                    cancel_service: service,
                    feedback_publisher: feedback,
                    status_publisher: status,
                },
            )
            .map_err(|e| ShellError::Dds(format!("action server {resolved}: {e:?}")))
    }

    /// An action client for `action_type` on `name`, as [`NodeShell::action_server`].
    pub fn action_client<G, R, F>(
        &mut self,
        name: &str,
        action_type: &str,
    ) -> Result<WireActionClient<G, R, F>, ShellError>
    where
        G: Serialize + DeserializeOwned + Clone + 'static,
        R: Serialize + DeserializeOwned + Clone + 'static,
        F: Serialize + DeserializeOwned + 'static,
    {
        self.action_client_with(name, action_type, ros2_client::ServiceMapping::Enhanced)
    }

    /// An action client in the request/reply layout `mapping`: `Enhanced` for the graph's
    /// own servers and rmw_fastrtps ones, `Cyclone` for a server on rmw_cyclonedds (which
    /// answers only requests that carry its header).
    pub fn action_client_with<G, R, F>(
        &mut self,
        name: &str,
        action_type: &str,
        mapping: ros2_client::ServiceMapping,
    ) -> Result<WireActionClient<G, R, F>, ShellError>
    where
        G: Serialize + DeserializeOwned + Clone + 'static,
        R: Serialize + DeserializeOwned + Clone + 'static,
        F: Serialize + DeserializeOwned + 'static,
    {
        let (ros_name, resolved) = self.resolved_name(name)?;
        let (pkg, ty) = split_type(action_type);
        let (service, feedback, status) = action_qos();
        self.node
            .create_action_client(
                mapping,
                &ros_name,
                &ros2_client::ActionTypeName::new(pkg, ty),
                ros2_client::action::ActionClientQosPolicies {
                    goal_service: service.clone(),
                    result_service: service.clone(),
                    cancel_service: service,
                    feedback_subscription: feedback,
                    status_subscription: status,
                },
            )
            .map_err(|e| ShellError::Dds(format!("action client {resolved}: {e:?}")))
    }
}

/// `pkg/msg/Name` -> (`pkg`, `Name`).
fn split_type(full: &str) -> (&str, &str) {
    let mut parts = full.split('/');
    let pkg = parts.next().unwrap_or(full);
    let name = parts.next_back().unwrap_or(full);
    (pkg, name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamValue;

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_owned).collect()
    }

    #[test]
    fn names_resolve_through_namespace_and_remaps() {
        let decls = [ParamDecl::new("x", ParamValue::Integer(1), "x")];
        let c = NodeConfig::from_args("camera", &decls, &argv("--ros-args -r __ns:=/robot -r /camera/color/image_raw:=/local/color -r rgbd:=frames")).unwrap();
        assert_eq!(c.namespace, "/robot");
        assert_eq!(c.resolve_topic("/camera/color/image_raw"), "/local/color");
        assert_eq!(c.resolve_topic("rgbd"), "/robot/frames");
        assert_eq!(c.resolve_topic("~/status"), "/robot/camera/status");
        assert_eq!(c.resolve_topic("/feeding/rgbd"), "/feeding/rgbd");
    }

    #[test]
    fn bad_configuration_exits_with_2() {
        let decls = [ParamDecl::new("x", ParamValue::Integer(1), "x")];
        let e = NodeConfig::from_args("camera", &decls, &argv("--ros-args -p x:=abc")).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let e = NodeConfig::from_args("camera", &decls, &argv("--ros-args -r __node:=bad-name"))
            .unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let env = Env {
            domain_id: Some("300".into()),
            ..Env::default()
        };
        assert!(matches!(env.domain(), Err(ShellError::DomainId(_))));
        assert_eq!(
            Env {
                domain_id: Some("42".into()),
                ..Env::default()
            }
            .domain()
            .unwrap(),
            42
        );
        assert_eq!(Env::default().domain().unwrap(), 0);
        let help = NodeConfig::from_args("camera", &decls, &argv("--help")).unwrap_err();
        assert_eq!(help.exit_code(), 0);
    }
}
