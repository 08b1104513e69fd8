//! The generic MuJoCo simulation core that every task builds on.

use crate::EnvsError;
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use sam_core::{BoxSpace, EnvError};

/// A compiled MuJoCo model with its data and a frame skip: Gymnasium's `MujocoEnv` without the
/// task logic.
///
/// - [`MujocoSim::simulate`] does what Gymnasium's `do_simulation` does: `ctrl = action`,
///   `frame_skip` calls of `mj_step`, then `mj_rnePostConstraint`; MuJoCo warnings (unstable
///   simulation, full contact buffers) become [`EnvError::Unstable`] instead of a silent reset.
/// - [`MujocoSim::set_state`] writes `qpos`/`qvel` and runs `mj_forward`, like Gymnasium's
///   `set_state`.
///
/// Names are looked up once, at construction of a task, with [`MujocoSim::body_id`] and
/// [`MujocoSim::site_id`].
#[derive(Debug)]
pub struct MujocoSim {
    data: MjData<Box<MjModel>>,
    frame_skip: usize,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    action_space: BoxSpace,
    dt: f64,
}

impl MujocoSim {
    /// Compiles an MJCF file.
    ///
    /// # Errors
    /// [`EnvsError::Model`] when MuJoCo rejects the file, [`EnvsError::Incompatible`] when
    /// `frame_skip` is 0 or the model has no actuator.
    pub fn from_xml_path(
        path: impl AsRef<std::path::Path>,
        frame_skip: usize,
    ) -> Result<Self, EnvsError> {
        let path = path.as_ref();
        let model = MjModel::from_xml(path).map_err(|e| EnvsError::Model {
            origin: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_model(model, frame_skip)
    }

    /// Compiles an MJCF document held in a string.
    ///
    /// # Errors
    /// As [`MujocoSim::from_xml_path`].
    pub fn from_xml_str(xml: &str, frame_skip: usize) -> Result<Self, EnvsError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| EnvsError::Model {
            origin: "<string>".into(),
            message: e.to_string(),
        })?;
        Self::from_model(model, frame_skip)
    }

    fn from_model(model: MjModel, frame_skip: usize) -> Result<Self, EnvsError> {
        if frame_skip == 0 {
            return Err(EnvsError::Incompatible(
                "frame_skip must be at least 1".into(),
            ));
        }
        let nu = model.ffi().nu as usize;
        if nu == 0 {
            return Err(EnvsError::Incompatible(
                "the model has no actuator to control".into(),
            ));
        }
        let ranges = model.actuator_ctrlrange();
        let limited = model.actuator_ctrllimited();
        let mut low = Vec::with_capacity(nu);
        let mut high = Vec::with_capacity(nu);
        for i in 0..nu {
            if limited[i] {
                low.push(ranges[i][0] as f32);
                high.push(ranges[i][1] as f32);
            } else {
                low.push(f32::NEG_INFINITY);
                high.push(f32::INFINITY);
            }
        }
        let action_space = BoxSpace::new(low, high)
            .map_err(|e| EnvsError::Incompatible(format!("actuator ranges: {e}")))?;
        let dt = model.opt().timestep * frame_skip as f64;
        let data = MjData::try_new(Box::new(model)).map_err(|e| EnvsError::Model {
            origin: "mj_makeData".into(),
            message: e.to_string(),
        })?;
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        Ok(Self {
            data,
            frame_skip,
            init_qpos,
            init_qvel,
            action_space,
            dt,
        })
    }

    /// The action space, from the actuators' `ctrlrange`.
    pub fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    /// Physics steps per environment step.
    pub fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    /// Seconds of simulated time per environment step: `timestep * frame_skip`.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Generalised positions.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Generalised velocities.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// `qpos` of the model's reference configuration (`qpos0`), as after `mj_resetData`.
    pub fn init_qpos(&self) -> &[f64] {
        &self.init_qpos
    }

    /// `qvel` after `mj_resetData` (zeros).
    pub fn init_qvel(&self) -> &[f64] {
        &self.init_qvel
    }

    /// The MuJoCo data, for reading anything the accessors here do not cover.
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// The compiled model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// Looks up a body by name.
    ///
    /// # Errors
    /// [`EnvsError::MissingName`].
    pub fn body_id(&self, name: &str) -> Result<usize, EnvsError> {
        self.model()
            .name_to_id(MjtObjBase::mjOBJ_BODY, name)
            .ok_or_else(|| EnvsError::MissingName {
                kind: "body",
                name: name.into(),
            })
    }

    /// Looks up a site by name.
    ///
    /// # Errors
    /// [`EnvsError::MissingName`].
    pub fn site_id(&self, name: &str) -> Result<usize, EnvsError> {
        self.model()
            .name_to_id(MjtObjBase::mjOBJ_SITE, name)
            .ok_or_else(|| EnvsError::MissingName {
                kind: "site",
                name: name.into(),
            })
    }

    /// Cartesian position of a body frame (`xpos`).
    pub fn body_xpos(&self, body: usize) -> [f64; 3] {
        self.data.xpos()[body]
    }

    /// Cartesian position of a site (`site_xpos`).
    pub fn site_xpos(&self, site: usize) -> [f64; 3] {
        self.data.site_xpos()[site]
    }

    /// Resets the data to the model's defaults (`mj_resetData`).
    pub fn reset_data(&mut self) {
        self.data.reset();
    }

    /// Writes a state and recomputes derived quantities (`mj_forward`).
    ///
    /// # Errors
    /// [`EnvError::StateDim`] or [`EnvError::NonFiniteState`]; the state is left unchanged.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError> {
        check_state("qpos", qpos, self.init_qpos.len())?;
        check_state("qvel", qvel, self.init_qvel.len())?;
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.act_mut().fill(0.0);
        self.data.forward();
        Ok(())
    }

    /// The raw dynamic state: `[time, qpos.., qvel.., act.., qacc_warmstart..]` — everything
    /// `mj_step` reads besides the control.
    pub fn raw_state(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(1 + 2 * self.init_qvel.len() + self.init_qpos.len());
        v.push(self.data.time());
        v.extend_from_slice(self.data.qpos());
        v.extend_from_slice(self.data.qvel());
        v.extend_from_slice(self.data.act());
        v.extend_from_slice(self.data.qacc_warmstart());
        v
    }

    /// Length of [`MujocoSim::raw_state`].
    pub fn raw_state_len(&self) -> usize {
        1 + self.data.qpos().len()
            + self.data.qvel().len()
            + self.data.act().len()
            + self.data.qacc_warmstart().len()
    }

    /// Writes a [`MujocoSim::raw_state`] back, without recomputing anything.
    ///
    /// # Errors
    /// [`EnvError::StateDim`] for a wrong length.
    pub fn set_raw_state(&mut self, raw: &[f64]) -> Result<(), EnvError> {
        check_state("raw state", raw, self.raw_state_len())?;
        let (nq, nv, na) = (
            self.data.qpos().len(),
            self.data.qvel().len(),
            self.data.act().len(),
        );
        self.data.set_time(raw[0]);
        let mut o = 1;
        self.data.qpos_mut().copy_from_slice(&raw[o..o + nq]);
        o += nq;
        self.data.qvel_mut().copy_from_slice(&raw[o..o + nv]);
        o += nv;
        self.data.act_mut().copy_from_slice(&raw[o..o + na]);
        o += na;
        self.data
            .qacc_warmstart_mut()
            .copy_from_slice(&raw[o..o + nv]);
        Ok(())
    }

    /// Recomputes derived quantities from the current state (`mj_forward`).
    pub fn forward(&mut self) {
        self.data.forward();
    }

    /// Applies `action` as the control and advances `frame_skip` physics steps.
    ///
    /// The caller validates the action (length, finiteness); MuJoCo clamps it to `ctrlrange`.
    ///
    /// # Errors
    /// [`EnvError::Unstable`] when MuJoCo raised a warning during the steps (for a diverging
    /// simulation MuJoCo has then already reset its data).
    pub fn simulate(&mut self, env_id: &str, action: &[f32]) -> Result<(), EnvError> {
        for (c, a) in self.data.ctrl_mut().iter_mut().zip(action) {
            *c = f64::from(*a);
        }
        for w in self.data.warning_mut().iter_mut() {
            w.number = 0;
        }
        for _ in 0..self.frame_skip {
            self.data.step();
        }
        self.data.rne_post_constraint();
        if let Some(kind) = self.data.warning().iter().position(|w| w.number > 0) {
            return Err(EnvError::Unstable {
                env: env_id.into(),
                warning: WARNING_NAMES.get(kind).copied().unwrap_or("unknown").into(),
                time: self.data.time(),
            });
        }
        Ok(())
    }
}

const WARNING_NAMES: [&str; 7] = [
    "mjWARN_INERTIA: non-positive inertia",
    "mjWARN_CONTACTFULL: contact buffer full",
    "mjWARN_CNSTRFULL: constraint buffer full",
    "mjWARN_BADQPOS: NaN or huge value in qpos",
    "mjWARN_BADQVEL: NaN or huge value in qvel",
    "mjWARN_BADQACC: NaN or huge value in qacc",
    "mjWARN_BADCTRL: NaN or huge value in ctrl",
];

fn check_state(what: &'static str, v: &[f64], expected: usize) -> Result<(), EnvError> {
    if v.len() != expected {
        return Err(EnvError::StateDim {
            what,
            expected,
            got: v.len(),
        });
    }
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(EnvError::NonFiniteState { what, index, value });
    }
    Ok(())
}
