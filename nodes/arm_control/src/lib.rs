//! `feeding-arm-control`'s core, without DDS. So far: the always-on safety monitor
//! ([`safety`]): wrench watchdog, frozen-sensor detection and per-phase force limits.
//! The AcquireFood action server and the closed-loop controller come with the acting issue.

pub mod safety;
