//! The errors of this crate: each names what is wrong (which file, link, joint or value).

/// Everything that can go wrong when loading a URDF, building a chain or evaluating it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The URDF could not be read or parsed.
    #[error("cannot read URDF {source_name}: {message}")]
    Urdf {
        /// The file path, or `<string>`.
        source_name: String,
        /// What the parser said.
        message: String,
    },
    /// The URDF's link/joint graph is not a tree (a link with two parent joints, or a cycle).
    #[error("URDF is not a tree: {0}")]
    NotATree(String),
    /// A link named by the caller is not in the URDF.
    #[error("link {0:?} is not in the URDF")]
    MissingLink(String),
    /// A link named by the caller is in the URDF but not in this chain.
    #[error("link {link:?} is not in the chain {base:?} -> {tip:?}")]
    LinkNotInChain {
        /// The link asked for.
        link: String,
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
    },
    /// The tip link does not hang below the base link.
    #[error("link {tip:?} is not below link {base:?} in the URDF tree")]
    NotConnected {
        /// The requested base link.
        base: String,
        /// The requested tip link.
        tip: String,
    },
    /// A joint named by the caller (or needed by the chain) is missing.
    #[error("joint {0:?} is not in the chain (or not among the given names)")]
    MissingJoint(String),
    /// A joint in the chain has a type this crate does not model.
    #[error("joint {joint:?} is {kind}; only revolute, continuous and fixed joints are supported")]
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
        /// Its type as URDF names it (or `mimic`).
        kind: String,
    },
    /// A joint's axis or origin is unusable (zero or non-finite axis, non-finite origin).
    #[error("joint {joint:?}: {what}")]
    BadJoint {
        /// The joint's name.
        joint: String,
        /// What is wrong with it.
        what: String,
    },
    /// A joint's limits are inconsistent (lower above upper, NaN).
    #[error("joint {joint:?}: invalid limits [{lower}, {upper}]")]
    InvalidLimits {
        /// The joint's name.
        joint: String,
        /// The lower position limit.
        lower: f64,
        /// The upper position limit.
        upper: f64,
    },
    /// The caller passed the wrong number of joint values.
    #[error("expected {expected} joint values (one per moving joint), got {got}")]
    WrongLength {
        /// How many the chain has.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint {joint:?}: {what} is not finite ({value})")]
    NotFinite {
        /// The joint's name.
        joint: String,
        /// Which quantity (position, velocity).
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A position outside the joint's range, with [`LimitPolicy::Error`](crate::LimitPolicy).
    #[error("joint {joint:?}: position {value} rad is outside [{min}, {max}] rad")]
    PositionOutOfLimits {
        /// The joint's name.
        joint: String,
        /// The value given.
        value: f64,
        /// The lower limit.
        min: f64,
        /// The upper limit.
        max: f64,
    },
    /// A speed above the joint's limit, with [`LimitPolicy::Error`](crate::LimitPolicy).
    #[error("joint {joint:?}: velocity {value} rad/s exceeds the limit {limit} rad/s")]
    VelocityOutOfLimits {
        /// The joint's name.
        joint: String,
        /// The value given.
        value: f64,
        /// The speed limit (absolute value).
        limit: f64,
    },
}
