//! `[hub]`: radius and motion, and a torque-driven hub's torque profile.

use super::{Ctx, MOTION_KINDS, TORQUE_KINDS};
use crate::scene::SceneError;
use crate::scene::raw::{RawHub, RawMotion, RawTorqueProfile};
use crate::scene::spec::{Hub, HubMotion};
use crate::simulator::TorqueProfile;

impl Ctx<'_, '_> {
    pub(super) fn hub(&self, raw: RawHub) -> Result<Hub, SceneError> {
        let radius = match raw.radius {
            Some(r) => self.non_negative("hub.radius", r)?,
            None => 0.0,
        };
        let motion = match raw.motion {
            Some(motion) => self.motion(motion)?,
            None => HubMotion::Fixed,
        };
        Ok(Hub { radius, motion })
    }

    fn motion(&self, raw: RawMotion) -> Result<HubMotion, SceneError> {
        const P: &str = "hub.motion";
        let kind = self.need(
            raw.kind,
            "hub.motion.kind",
            &format!("one of {MOTION_KINDS}"),
        )?;
        let present = [
            ("rate", raw.rate.is_some()),
            ("ramp", raw.ramp.is_some()),
            ("inertia", raw.inertia.is_some()),
            ("profile", raw.profile.is_some()),
        ];
        let rate = |what: &str| -> Result<f64, SceneError> {
            let rate = self.need(raw.rate, "hub.motion.rate", what)?;
            self.finite("hub.motion.rate", rate)
        };
        match kind.as_str() {
            "fixed" => {
                self.only(P, &kind, &present, &[])?;
                Ok(HubMotion::Fixed)
            }
            "constant_rate" => {
                self.only(P, &kind, &present, &["rate"])?;
                Ok(HubMotion::ConstantRate {
                    rate: rate("hub rate in rad/s, by kind \"constant_rate\"")?,
                })
            }
            "spin_up" => {
                self.only(P, &kind, &present, &["rate", "ramp"])?;
                let rate = rate("final hub rate in rad/s, by kind \"spin_up\"")?;
                let ramp = self.need(
                    raw.ramp,
                    "hub.motion.ramp",
                    "spin-up time in s, > 0, by kind \"spin_up\"",
                )?;
                let ramp = self.positive("hub.motion.ramp", ramp)?;
                Ok(HubMotion::SpinUp { rate, ramp })
            }
            "torque" => {
                self.only(P, &kind, &present, &["inertia", "profile"])?;
                let inertia = self.need(
                    raw.inertia,
                    "hub.motion.inertia",
                    "hub inertia about e3 in kg m², > 0, by kind \"torque\"",
                )?;
                let inertia = self.positive("hub.motion.inertia", inertia)?;
                let profile = self.need(
                    raw.profile,
                    "hub.motion.profile",
                    &format!("a torque profile {{ kind = ... }}, kinds: {TORQUE_KINDS}"),
                )?;
                Ok(HubMotion::Torque {
                    inertia,
                    profile: self.torque_profile(profile)?,
                })
            }
            _ => Err(self.bad(
                "hub.motion.kind",
                Some(format!("{kind:?}")),
                format!("unknown motion kind (allowed: {MOTION_KINDS})"),
            )),
        }
    }

    fn torque_profile(&self, raw: RawTorqueProfile) -> Result<TorqueProfile, SceneError> {
        const P: &str = "hub.motion.profile";
        let kind = self.need(
            raw.kind,
            "hub.motion.profile.kind",
            &format!("one of {TORQUE_KINDS}"),
        )?;
        let present = [
            ("amplitude", raw.amplitude.is_some()),
            ("duration", raw.duration.is_some()),
        ];
        let amplitude = || -> Result<f64, SceneError> {
            let a = self.need(
                raw.amplitude,
                "hub.motion.profile.amplitude",
                "torque in N m",
            )?;
            self.finite("hub.motion.profile.amplitude", a)
        };
        let duration = || -> Result<f64, SceneError> {
            let d = self.need(
                raw.duration,
                "hub.motion.profile.duration",
                "duration in s, > 0",
            )?;
            self.positive("hub.motion.profile.duration", d)
        };
        match kind.as_str() {
            "bang_bang" => {
                self.only(P, &kind, &present, &["amplitude", "duration"])?;
                Ok(TorqueProfile::BangBang {
                    amplitude: amplitude()?,
                    duration: duration()?,
                })
            }
            "constant" => {
                self.only(P, &kind, &present, &["amplitude"])?;
                Ok(TorqueProfile::Constant {
                    amplitude: amplitude()?,
                })
            }
            "pulse" => {
                self.only(P, &kind, &present, &["amplitude", "duration"])?;
                Ok(TorqueProfile::Pulse {
                    amplitude: amplitude()?,
                    duration: duration()?,
                })
            }
            _ => Err(self.bad(
                "hub.motion.profile.kind",
                Some(format!("{kind:?}")),
                format!("unknown torque profile kind (allowed: {TORQUE_KINDS})"),
            )),
        }
    }
}
