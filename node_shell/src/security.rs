//! ROS 2 security (SROS2) for a node's participant: which enclave of which keystore it
//! uses, read from the same environment variables `rcl` reads, and the checks `rcl` makes
//! before a participant is created.
//!
//! - `ROS_SECURITY_ENABLE=true` turns security on (any other value, or unset, is off, as in ROS 2);
//! - `ROS_SECURITY_STRATEGY=Enforce` makes a missing keystore or enclave file an error;
//!   `Permissive` (the ROS 2 default) runs without security then, with a warning;
//! - `ROS_SECURITY_KEYSTORE` is the keystore (the layout `ros2 security create_keystore`
//!   and `scripts/make_keystore.sh` make);
//! - `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave E`, else `/`, names the
//!   enclave: its files are in `KEYSTORE/enclaves/E/`.
//!
//! RustDDS then authenticates peers against the identity CA, checks its own and each
//! peer's permissions document (signed by the permissions CA) and encrypts as the
//! governance document says.

use std::path::{Path, PathBuf};

/// The files of an enclave, as `rmw_dds_common` names them.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// Why security could not be set up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SecurityError {
    /// `ROS_SECURITY_STRATEGY` is neither `Enforce` nor `Permissive`.
    #[error("ROS_SECURITY_STRATEGY={0:?}: expected Enforce or Permissive")]
    Strategy(String),
    /// Security is on and enforced but `ROS_SECURITY_KEYSTORE` is unset or empty.
    #[error("ROS_SECURITY_ENABLE=true and ROS_SECURITY_STRATEGY=Enforce, but ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    /// The enclave name is not an absolute ROS name.
    #[error("enclave {0:?} is not an absolute name like /feeding/camera")]
    EnclaveName(String),
    /// Enforced, and the enclave lacks files.
    #[error("enclave {enclave} in keystore {keystore}: missing {missing:?} (make it with scripts/make_keystore.sh)")]
    Missing {
        /// The keystore.
        keystore: PathBuf,
        /// The enclave.
        enclave: String,
        /// The files not found.
        missing: Vec<String>,
    },
}

/// The security variables of the environment.
#[derive(Debug, Clone, Default)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE`.
    pub enable: Option<String>,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Option<String>,
    /// `ROS_SECURITY_KEYSTORE`.
    pub keystore: Option<String>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// From the process environment.
    pub fn from_process() -> Self {
        Self {
            enable: std::env::var("ROS_SECURITY_ENABLE").ok(),
            strategy: std::env::var("ROS_SECURITY_STRATEGY").ok(),
            keystore: std::env::var("ROS_SECURITY_KEYSTORE").ok(),
            enclave_override: std::env::var("ROS_SECURITY_ENCLAVE_OVERRIDE").ok(),
        }
    }
}

/// What the participant is to do about security.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SecurityPlan {
    /// No security (not enabled).
    Off,
    /// Enabled but permissive, and the enclave is incomplete: run without security.
    /// The text says why (for a warning).
    PermissiveWithout(String),
    /// Use this enclave.
    Enclave {
        /// The enclave's name.
        name: String,
        /// Its directory.
        dir: PathBuf,
    },
}

/// Decides, as `rcl` does, whether and with which enclave directory security is used.
/// `enclave_arg` is `--enclave` from the command line.
pub fn plan(env: &SecurityEnv, enclave_arg: Option<&str>) -> Result<SecurityPlan, SecurityError> {
    if env.enable.as_deref() != Some("true") {
        return Ok(SecurityPlan::Off);
    }
    let enforce = match env.strategy.as_deref().map(str::trim) {
        None | Some("") | Some("Permissive") => false,
        Some("Enforce") => true,
        Some(other) => return Err(SecurityError::Strategy(other.to_owned())),
    };
    let enclave = env
        .enclave_override
        .as_deref()
        .filter(|s| !s.is_empty())
        .or(enclave_arg)
        .unwrap_or("/")
        .to_owned();
    if !enclave.starts_with('/') || enclave.contains("..") || enclave.contains("//") {
        return Err(SecurityError::EnclaveName(enclave));
    }
    let Some(keystore) = env.keystore.as_deref().filter(|s| !s.is_empty()) else {
        return if enforce {
            Err(SecurityError::NoKeystore)
        } else {
            Ok(SecurityPlan::PermissiveWithout(
                "ROS_SECURITY_KEYSTORE is not set".to_owned(),
            ))
        };
    };
    let keystore = PathBuf::from(keystore);
    let dir = enclave_dir(&keystore, &enclave);
    let missing: Vec<String> = ENCLAVE_FILES
        .iter()
        .filter(|f| !dir.join(f).is_file())
        .map(|f| (*f).to_owned())
        .collect();
    if missing.is_empty() {
        Ok(SecurityPlan::Enclave { name: enclave, dir })
    } else if enforce {
        Err(SecurityError::Missing {
            keystore,
            enclave,
            missing,
        })
    } else {
        Ok(SecurityPlan::PermissiveWithout(format!(
            "enclave {enclave} in {}: missing {missing:?}",
            keystore.display()
        )))
    }
}

/// `KEYSTORE/enclaves/E` for an enclave `/E`.
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    let mut dir = keystore.join("enclaves");
    for part in enclave.split('/').filter(|p| !p.is_empty()) {
        dir.push(part);
    }
    dir
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn env(enable: &str, strategy: &str, keystore: Option<&Path>) -> SecurityEnv {
        SecurityEnv {
            enable: Some(enable.to_owned()),
            strategy: Some(strategy.to_owned()),
            keystore: keystore.map(|k| k.display().to_string()),
            enclave_override: None,
        }
    }

    fn keystore_with(enclave: &str, files: &[&str]) -> tempfile::TempDir {
        let ks = tempfile::tempdir().unwrap();
        let dir = enclave_dir(ks.path(), enclave);
        std::fs::create_dir_all(&dir).unwrap();
        for f in files {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        ks
    }

    #[test]
    fn off_unless_exactly_true() {
        for v in ["", "1", "TRUE", "false"] {
            assert_eq!(
                plan(&env(v, "Enforce", None), None).unwrap(),
                SecurityPlan::Off
            );
        }
        assert_eq!(
            plan(&SecurityEnv::default(), None).unwrap(),
            SecurityPlan::Off
        );
    }

    #[test]
    fn enforce_needs_keystore_and_every_file() {
        assert_eq!(
            plan(&env("true", "Enforce", None), None),
            Err(SecurityError::NoKeystore)
        );
        let ks = keystore_with("/feeding/camera", &ENCLAVE_FILES[..4]);
        match plan(
            &env("true", "Enforce", Some(ks.path())),
            Some("/feeding/camera"),
        ) {
            Err(SecurityError::Missing { missing, .. }) => {
                assert_eq!(missing, vec!["governance.p7s", "permissions.p7s"])
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn permissive_runs_without_when_incomplete() {
        let ks = keystore_with("/", &[]);
        assert!(matches!(
            plan(&env("true", "Permissive", Some(ks.path())), None).unwrap(),
            SecurityPlan::PermissiveWithout(_)
        ));
        assert!(matches!(
            plan(&env("true", "", None), None).unwrap(),
            SecurityPlan::PermissiveWithout(_)
        ));
    }

    #[test]
    fn override_wins_over_argument() {
        let ks = keystore_with("/a/b", &ENCLAVE_FILES);
        let mut e = env("true", "Enforce", Some(ks.path()));
        assert_eq!(
            plan(&e, Some("/a/b")).unwrap(),
            SecurityPlan::Enclave {
                name: "/a/b".into(),
                dir: ks.path().join("enclaves/a/b")
            }
        );
        e.enclave_override = Some("/other".into());
        assert!(matches!(
            plan(&e, Some("/a/b")),
            Err(SecurityError::Missing { enclave, .. }) if enclave == "/other"
        ));
    }

    #[test]
    fn bad_values_are_named() {
        let e = env("true", "enforce", None);
        assert_eq!(
            plan(&e, None),
            Err(SecurityError::Strategy("enforce".into()))
        );
        let e = env("true", "Enforce", Some(Path::new("/tmp")));
        for bad in ["relative", "/a/../b", "/a//b"] {
            assert_eq!(
                plan(&e, Some(bad)),
                Err(SecurityError::EnclaveName(bad.into()))
            );
        }
    }
}
