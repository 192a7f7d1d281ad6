//! `dm_control/suite/swimmer.py`: an n-link swimmer in a viscous fluid reaching a target.
//!
//! The model is generated from `swimmer.xml` as dm_control's `_make_model` does: n − 1
//! segments chained below the head, each with a limited hinge (±360/n degrees), a motor, a
//! velocimeter and a gyro; tracking cameras scaled by n/6.
//!
//! Observation (swimmer6: 25): `joints` = qpos[3:] (n − 1), `to_target` = target − nose in
//! the head frame, xy (2), `body_velocities` = [vx, vy, wz] of every body's local velocity
//! (3n). The target's xy position is the task state (`{"target": [x, y]}`).

use rand_distr::{Distribution, Uniform};
use s2v_sim::{AssetSource, Data, Model, ObjKind, SimError};
use xml::reader::XmlEvent as ReadEvent;
use xml::writer::XmlEvent as WriteEvent;

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    json_array, randomize_limited_and_rotational_joints, uniform, DmcTask, EpisodeInit, ModelEdit,
    ModelSource,
};
use crate::TaskRng;

/// Readings before the per-body velocimeter/gyro pairs (nose_pos, target_pos, head axes).
const LEADING_SENSOR_VALUES: usize = 12;
const CLOSE_TARGET_PROBABILITY: f64 = 0.2;

pub struct Swimmer {
    n_bodies: usize,
    target_geom: usize,
    nose_geom: usize,
    head_body: usize,
    target_light: usize,
    target_size: f64,
    target_z: f64,
    light_z: f64,
    target: [f64; 2],
}

impl Swimmer {
    /// `n_bodies` ≥ 3 (dm_control's swimmer6 and swimmer15 use 6 and 15).
    pub fn new(n_bodies: usize) -> Self {
        Self {
            n_bodies,
            target_geom: 0,
            nose_geom: 0,
            head_body: 0,
            target_light: 0,
            target_size: 0.0,
            target_z: 0.0,
            light_z: 0.0,
            target: [0.0; 2],
        }
    }

    fn nose_to_target(&self, data: &Data) -> [f64; 2] {
        let g = data.geom_xpos();
        let (t, n) = (3 * self.target_geom, 3 * self.nose_geom);
        let d = [g[t] - g[n], g[t + 1] - g[n + 1], g[t + 2] - g[n + 2]];
        let m = data.body_xmat(self.head_body);
        let col = |j: usize| d[0] * m[j] + d[1] * m[3 + j] + d[2] * m[6 + j];
        [col(0), col(1)]
    }
}

fn xml_error(e: impl std::fmt::Display) -> SimError {
    SimError::ModelLoad {
        source_name: "swimmer.xml (generated)".into(),
        message: e.to_string(),
    }
}

/// dm_control's `_make_model(n_bodies)`.
pub fn make_model_xml(n_bodies: usize) -> Result<String, SimError> {
    if n_bodies < 3 {
        return Err(xml_error(format!(
            "at least 3 bodies required, got {n_bodies}"
        )));
    }
    let path = AssetSource::DmControl.path("swimmer.xml")?;
    let source = std::fs::read_to_string(&path)
        .map_err(|e| xml_error(format!("{}: {e}", path.display())))?;
    let reader = xml::EventReader::new(source.as_bytes());
    let mut out = Vec::new();
    let mut writer = xml::EmitterConfig::new()
        .perform_indent(true)
        .create_writer(&mut out);
    let mut path_stack: Vec<String> = Vec::new();
    let joint_limit = 360.0 / n_bodies as f64;
    let scale = n_bodies as f64 / 6.0;
    for event in reader {
        let event = event.map_err(xml_error)?;
        match &event {
            ReadEvent::Whitespace(_) | ReadEvent::Comment(_) => continue,
            ReadEvent::StartElement {
                name, attributes, ..
            } => {
                let tag = name.local_name.clone();
                let scaled_pos = (tag == "camera"
                    && path_stack.len() == 3
                    && attributes
                        .iter()
                        .any(|a| a.name.local_name == "mode" && a.value == "trackcom"))
                .then(|| {
                    let pos = attributes.iter().find(|a| a.name.local_name == "pos");
                    pos.map(|p| {
                        p.value
                            .split_whitespace()
                            .map(|v| v.parse::<f64>().map(|x| (x * scale).to_string()))
                            .collect::<Result<Vec<_>, _>>()
                            .map(|v| v.join(" "))
                    })
                })
                .flatten()
                .transpose()
                .map_err(xml_error)?;
                let mut start = WriteEvent::start_element(tag.as_str());
                for a in attributes {
                    let value = match (&scaled_pos, a.name.local_name.as_str()) {
                        (Some(pos), "pos") => pos.as_str(),
                        _ => a.value.as_str(),
                    };
                    start = start.attr(a.name.local_name.as_str(), value);
                }
                writer.write(start).map_err(xml_error)?;
                path_stack.push(tag);
                continue;
            }
            ReadEvent::EndElement { name } => {
                let depth = path_stack.len();
                if name.local_name == "body" && depth == 3 && path_stack[1] == "worldbody" {
                    write_segments(&mut writer, n_bodies, joint_limit)?;
                }
                if name.local_name == "mujoco" && depth == 1 {
                    write_actuators_and_sensors(&mut writer, n_bodies)?;
                }
                path_stack.pop();
            }
            _ => {}
        }
        if let Some(w) = event.as_writer_event() {
            writer.write(w).map_err(xml_error)?;
        }
    }
    String::from_utf8(out).map_err(xml_error)
}

fn write_segments<W: std::io::Write>(
    writer: &mut xml::EventWriter<W>,
    n_bodies: usize,
    joint_limit: f64,
) -> Result<(), SimError> {
    let range = format!("{} {}", -joint_limit, joint_limit);
    for i in 0..n_bodies - 1 {
        let (body, visual, inertial) = (
            format!("segment_{i}"),
            format!("visual_{i}"),
            format!("inertial_{i}"),
        );
        let (site, joint) = (format!("site_{i}"), format!("joint_{i}"));
        let mut w = |e: WriteEvent<'_>| writer.write(e).map_err(xml_error);
        w(WriteEvent::start_element("body")
            .attr("name", &body)
            .attr("pos", "0 .1 0")
            .into())?;
        w(WriteEvent::start_element("geom")
            .attr("class", "visual")
            .attr("name", &visual)
            .into())?;
        w(WriteEvent::end_element().into())?;
        w(WriteEvent::start_element("geom")
            .attr("class", "inertial")
            .attr("name", &inertial)
            .into())?;
        w(WriteEvent::end_element().into())?;
        w(WriteEvent::start_element("site").attr("name", &site).into())?;
        w(WriteEvent::end_element().into())?;
        w(WriteEvent::start_element("joint")
            .attr("name", &joint)
            .attr("range", &range)
            .into())?;
        w(WriteEvent::end_element().into())?;
    }
    for _ in 0..n_bodies - 1 {
        writer.write(WriteEvent::end_element()).map_err(xml_error)?;
    }
    Ok(())
}

fn write_actuators_and_sensors<W: std::io::Write>(
    writer: &mut xml::EventWriter<W>,
    n_bodies: usize,
) -> Result<(), SimError> {
    let mut w = |e: WriteEvent<'_>| writer.write(e).map_err(xml_error);
    w(WriteEvent::start_element("actuator").into())?;
    for i in 0..n_bodies - 1 {
        let (motor, joint) = (format!("motor_{i}"), format!("joint_{i}"));
        w(WriteEvent::start_element("motor")
            .attr("name", &motor)
            .attr("joint", &joint)
            .into())?;
        w(WriteEvent::end_element().into())?;
    }
    w(WriteEvent::end_element().into())?;
    w(WriteEvent::start_element("sensor").into())?;
    for i in 0..n_bodies - 1 {
        let (vel, gyro, site) = (
            format!("velocimeter_{i}"),
            format!("gyro_{i}"),
            format!("site_{i}"),
        );
        w(WriteEvent::start_element("velocimeter")
            .attr("name", &vel)
            .attr("site", &site)
            .into())?;
        w(WriteEvent::end_element().into())?;
        w(WriteEvent::start_element("gyro")
            .attr("name", &gyro)
            .attr("site", &site)
            .into())?;
        w(WriteEvent::end_element().into())?;
    }
    w(WriteEvent::end_element().into())?;
    Ok(())
}

impl DmcTask for Swimmer {
    fn name(&self) -> String {
        format!("swimmer-swimmer{}", self.n_bodies)
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::Generated {
            virtual_name: "swimmer.xml",
            xml: make_model_xml(self.n_bodies)?,
        })
    }
    fn time_limit(&self) -> f64 {
        30.0
    }
    fn control_timestep(&self) -> Option<f64> {
        Some(0.03)
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.target_geom = model.require_id(ObjKind::Geom, "target")?;
        self.nose_geom = model.require_id(ObjKind::Geom, "nose")?;
        self.head_body = model.require_id(ObjKind::Body, "head")?;
        self.target_size = model.geom_size()[3 * self.target_geom];
        self.target_z = model.geom_pos()[3 * self.target_geom + 2];
        // `target_light` is the only light attached to the world body.
        self.target_light = model
            .light_bodyid()
            .iter()
            .position(|&body| body == 0)
            .ok_or_else(|| xml_error("no world-body light (target_light)"))?;
        self.light_z = model.light_pos()[3 * self.target_light + 2];
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        randomize_limited_and_rotational_joints(init.data, rng);
        let close = Uniform::new(0.0, 1.0).sample(rng) < CLOSE_TARGET_PROBABILITY;
        let bound = if close { 0.3 } else { 2.0 };
        self.target = [uniform(rng, -bound, bound), uniform(rng, -bound, bound)];
    }
    fn episode_model_edits(&self) -> Vec<ModelEdit> {
        let [x, y] = self.target;
        vec![
            ModelEdit::GeomPos {
                geom: self.target_geom,
                pos: [x, y, self.target_z],
            },
            ModelEdit::LightPos {
                light: self.target_light,
                pos: [x, y, self.light_z],
            },
        ]
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(&data.qpos()[3..]);
        out.extend_from_slice(&self.nose_to_target(data));
        for v in data.sensordata()[LEADING_SENSOR_VALUES..].chunks_exact(6) {
            out.extend_from_slice(&[v[0], v[1], v[5]]);
        }
    }
    fn reward(&self, data: &Data) -> f64 {
        let [x, y] = self.nose_to_target(data);
        let d = (x * x + y * y).sqrt();
        tol(
            d,
            (0.0, self.target_size),
            5.0 * self.target_size,
            Sigmoid::LongTail,
            DEFAULT_VALUE_AT_MARGIN,
        )
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({ "target": self.target })
    }
    fn set_task_state(
        &mut self,
        _data: &mut Data,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        self.target = json_array::<2>(state, "target")?;
        Ok(())
    }
}
