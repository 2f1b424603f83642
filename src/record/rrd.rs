//! Rerun (.rrd) recorder.
//!
//! Timelines: `step` (sequence) and `sim_time` (a duration timeline shown in
//! seconds). The wall-clock `log_time` timeline is switched off and no
//! recording start time is written, so the logged content depends only on the
//! run (Rerun's row and chunk ids still carry their own clocks, so the bytes
//! differ between runs).
//!
//! Entities, see [`crate::record::names`] for the shared ones:
//! - `rod/centerline` LineStrips3D, `rod/ribbon` Mesh3D, `rod/triads` Arrows3D
//!   (per point D1 red, D2 green, D3 blue, in that order, of length
//!   `triad_length`), `rod/triad_sample` Arrows3D (the same at every few
//!   points, [`crate::record::drawing::sample_points`], three kernel widths
//!   long), `rod/twist_density` and `rod/curvature` Points3D (the points
//!   coloured by the field on the run's fixed scale,
//!   [`crate::record::drawing::ColorScales`]), `rod/strains` (per segment
//!   `[Ω1, Ω2, Ω3]` as an `AnyValues` component `strains`, f32), on every
//!   geometry frame; `rod/contacts` Points3D (a labelled point midway
//!   between the two points of each self-contact site) with the topology
//!   stream;
//! - the scalar fields of [`crate::record::schema::FIELDS`] (`energy/<part>`,
//!   `diagnostics/<name>`, `time/step`) as Scalars on every scalar frame;
//! - static: `box` (Boxes3D, the periodic cube), view coordinates at `/`,
//!   SeriesLines styles, `scene` (TextDocument with the resolved scene TOML),
//!   `ibrod` (the run's facts, [`crate::record::RunFacts::texts`], a text
//!   component each: scene name, version, triad length, ...);
//! - `log` (TextLog) when the run stopped with an error.
//!
//! The blueprint ([`viewer_blueprint`], sent with the first geometry frame)
//! lays out a 3D view of `rod/**` and `box` beside two time series views,
//! the energies (`energy/**`) over Tw, Wr and Lk (`diagnostics/twist`,
//! `writhe`, `linking`); the 3D view's eye frames the first recorded rod
//! ([`framing`]); the sampled triads and the contact sites show, the
//! triads at every point and the coloured centerlines start hidden
//! ([`HIDDEN_AT_FIRST`]); the time panel starts on `sim_time`.

use super::drawing::{
    contact_label, contact_point, contact_radius, contact_sites, point_value, sample_length,
    sample_points, sample_radius, ColorScales, LineField, CONTACT_COLOR, TRIAD_COLORS,
};
use super::facts::{RunFacts, TOML_KEY};
use super::live::LiveLink;
use super::mcap_log::triad_thickness;
use super::sink::{ensure_finite, ensure_geometry_finite, names, Frame, Recorder, RunEnd};
use crate::error::RecordError;
use crate::record::schema::{Group, Quantity, ScalarRow, FIELDS};
use glam::DVec3;
use rerun::blueprint::components::{Eye3DKind, PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, SelectionPanel, Spatial3DView,
    TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_log_types::{BlueprintActivationCommand, StoreId};
use rerun::external::re_sdk_types::blueprint::archetypes::{EntityBehavior, EyeControls3D};
use rerun::log::LogMsg;
use rerun::{
    AnyValues, Arrows3D, Boxes3D, Color, EntityPath, LineStrips3D, Mesh3D, Points3D,
    RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines, TextDocument, TextLog,
    ViewCoordinates,
};
use std::path::{Path, PathBuf};

/// Application id of every ibrod recording.
pub const APPLICATION_ID: &str = "ibrod";
/// The sequence timeline.
pub const TIMELINE_STEP: &str = "step";
/// The simulated-time timeline (a duration, in seconds).
pub const TIMELINE_TIME: &str = "sim_time";
/// Per-segment strains.
pub const STRAINS: &str = "rod/strains";
/// Component name of the strains in [`STRAINS`].
pub const STRAINS_COMPONENT: &str = "strains";
/// Static outline of the periodic box.
pub const BOX: &str = "box";
/// Static resolved scene (TextDocument).
pub const SCENE: &str = "scene";
/// Static run facts (AnyValues).
pub const RUN_INFO: &str = "ibrod";
/// Error log at the end of a failed run.
pub const LOG: &str = "log";

const CENTERLINE_COLOR: [u8; 3] = [240, 200, 60];
const RIBBON_COLOR: [u8; 4] = [90, 170, 230, 255];

/// Writes a run to a Rerun `.rrd` file, or streams it live
/// ([`RerunRecorder::live`]).
pub struct RerunRecorder {
    /// The file, or for a live stream the receiver's name (in messages).
    path: PathBuf,
    /// The live stream that takes the place of the file.
    live: Option<LiveLink>,
    rec: Option<RecordingStream>,
    info: Option<RunFacts>,
    /// The blueprint goes out with the first geometry frame (its eye frames
    /// that rod), else at the end.
    blueprint_sent: bool,
    /// The entity path of each [`FIELDS`] entry.
    scalar_paths: Vec<EntityPath>,
    /// The coloured centerlines' scales, fixed at the first drawn state.
    scales: Option<ColorScales>,
    // Scratch buffers, reused across frames.
    points: Vec<[f32; 3]>,
    ribbon: Vec<[f32; 3]>,
    ribbon_indices: Vec<[u32; 3]>,
    origins: Vec<[f32; 3]>,
    vectors: Vec<[f32; 3]>,
    colors: Vec<Color>,
    strains: Vec<[f32; 3]>,
    segment_colors: Vec<Color>,
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn color(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// Vertical field of view of Rerun's 3D eye, degrees.
pub const EYE_FOV_Y_DEG: f64 = 55.0;
/// Azimuth (from +x towards +y) and elevation of the 3D view's eye as seen
/// from the rod, degrees: beside a rod along z, a little above it.
pub const EYE_AZIMUTH_DEG: f64 = -60.0;
/// See [`EYE_AZIMUTH_DEG`].
pub const EYE_ELEVATION_DEG: f64 = 20.0;
/// The framed sphere is the first rod's bounding sphere times this margin.
pub const EYE_MARGIN: f64 = 1.1;
/// Radius of the drawn triad arrows, cm: half the MCAP triads' line
/// thickness ([`triad_thickness`], `w / 8`), so both viewers draw the same
/// lines.
pub fn triad_radius(ribbon_width: f64) -> f64 {
    0.5 * triad_thickness(ribbon_width)
}
/// The triads at every point start hidden in the 3D view (the blueprint
/// panel's eye icon on `rod/triads` shows them): they hide the centerline
/// and the ribbon. The sample `rod/triad_sample` shows from the start.
pub const TRIADS_VISIBLE: bool = false;

/// The entities the 3D view starts with hidden, each a toggle away: the
/// triads at every point and the two coloured centerlines.
pub const HIDDEN_AT_FIRST: [&str; 3] = [names::TRIADS, names::TWIST_DENSITY, names::CURVATURE];

/// Name of the time series view of Tw, Wr and Lk.
pub const TOPOLOGY_VIEW: &str = "Tw, Wr, Lk (turns)";

/// The entities of the Tw, Wr, Lk view.
pub const TOPOLOGY_SERIES: [&str; 3] = [
    "diagnostics/twist",
    "diagnostics/writhe",
    "diagnostics/linking",
];

/// The legend name of a scalar field's series: `Tw`, `Wr` and `Lk` for the
/// topology view's three, the field's name otherwise.
fn series_name(q: Quantity) -> &'static str {
    match q {
        Quantity::Twist => "Tw",
        Quantity::Writhe => "Wr",
        Quantity::Linking => "Lk",
        _ => q.field().name,
    }
}

/// Where the 3D view's eye starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    /// The point the eye looks at and orbits around (the centre of the
    /// rod's bounding box).
    pub target: DVec3,
    /// The eye.
    pub position: DVec3,
    /// Radius of the framed sphere.
    pub radius: f64,
}

/// The eye that frames the rod `points`: it looks at the centre of their
/// bounding box from the direction of [`EYE_AZIMUTH_DEG`] and
/// [`EYE_ELEVATION_DEG`], at the distance at which the bounding sphere
/// (times [`EYE_MARGIN`], at least two kernel widths) fills the view's
/// height. A rod that relaxes, buckles or coils stays within the sphere of
/// its first frame (it neither stretches nor drifts far), so one eye serves
/// the whole run; `None` without finite points.
pub fn framing(points: &[DVec3], info: &RunFacts) -> Option<Framing> {
    let mut finite = points.iter().filter(|p| p.is_finite());
    let first = *finite.next()?;
    let (lo, hi) = finite.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let target = 0.5 * (lo + hi);
    let reach = points
        .iter()
        .filter(|p| p.is_finite())
        .map(|p| p.distance(target))
        .fold(0.0, f64::max);
    let radius = (EYE_MARGIN * reach).max(2.0 * info.kernel_width.max(info.ribbon_width));
    let (az, el) = (EYE_AZIMUTH_DEG.to_radians(), EYE_ELEVATION_DEG.to_radians());
    let direction = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let distance = radius / (0.5 * EYE_FOV_Y_DEG.to_radians()).sin();
    Some(Framing {
        target,
        position: target + distance * direction,
        radius,
    })
}

/// The blueprint path of an entity's behaviour in a view, relative to the
/// view (`ViewContents/overrides/rod/triads/visualizers`).
pub fn behavior_path(entity: &str) -> String {
    format!("ViewContents/overrides/{entity}/visualizers")
}

/// The blueprint: the 3D view of `rod/**` and `box` beside the energy plot
/// over the Tw, Wr, Lk plot ([`TOPOLOGY_VIEW`]), the selection and time
/// panels collapsed (the time panel keeps its scrubber, on the `sim_time`
/// timeline, following the newest frame: a finished file opens on its
/// last, a live run shows each as it comes), and in the 3D view the eye of `framing` (else Rerun's own),
/// the entities of [`HIDDEN_AT_FIRST`] hidden and arrows drawn at
/// [`triad_radius`] unless they carry their own radius (the sample does).
/// Returns the blueprint store's messages and the command that activates
/// it, for [`RecordingStream::send_blueprint`].
///
/// Rerun's Rust blueprint API has no 3D view properties or entity
/// behaviours, so the layout is built by it and these two are logged into
/// the same blueprint store at the paths its Python API uses
/// (`view/<id>/EyeControls3D`, `view/<id>/` + [`behavior_path`]).
pub fn viewer_blueprint(
    info: &RunFacts,
    framing: Option<Framing>,
) -> Result<(Vec<LogMsg>, BlueprintActivationCommand), String> {
    let radius = triad_radius(info.ribbon_width) as f32;
    let view3d: ContainerLike = Spatial3DView::new("rod")
        .with_origin("/")
        .with_contents(["+ /rod/**", "+ /box"])
        .with_defaults(&Arrows3D::update_fields().with_radii([radius]))
        .into();
    let view_path = match &view3d {
        ContainerLike::View(v) => v.blueprint_path(),
        _ => return Err("the 3D view is not a view".to_string()),
    };
    let energy = TimeSeriesView::new("energy")
        .with_origin("/energy")
        .with_contents(["+ /energy/**"]);
    let topology = TimeSeriesView::new(TOPOLOGY_VIEW)
        .with_origin("/diagnostics")
        .with_contents(TOPOLOGY_SERIES.map(|p| format!("+ /{p}")));
    let plots = Vertical::new([energy.into(), topology.into()]).with_row_shares([0.5, 0.5]);
    let blueprint =
        Blueprint::new(Horizontal::new([view3d, plots.into()]).with_column_shares([0.6, 0.4]))
            .with_auto_views(false)
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_state(PanelState::Collapsed)
                    .with_timeline(TIMELINE_TIME)
                    .with_play_state(PlayState::Following),
            );
    let e = |e: rerun::RecordingStreamError| e.to_string();
    // The SDK builds the layout's messages; a memory stream catches them.
    let (layout, caught) = RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(rerun::external::re_log_types::RecordingId::random())
        .memory()
        .map_err(e)?;
    blueprint
        .send(&layout, BlueprintActivation::default())
        .map_err(e)?;
    layout.flush_blocking().map_err(|e| e.to_string())?;
    let mut msgs = Vec::new();
    let mut activation = None;
    for msg in caught.take() {
        match msg {
            LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
            m if m.store_id().kind() == rerun::StoreKind::Blueprint => msgs.push(m),
            _ => {}
        }
    }
    let activation = activation.ok_or("the SDK sent no blueprint activation")?;
    let store: &StoreId = &activation.blueprint_id;
    // The view properties, logged into the same blueprint store.
    let (extra, caught) = RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(store.recording_id().clone())
        .blueprint()
        .memory()
        .map_err(e)?;
    extra.set_log_time_enabled(false);
    extra.set_log_tick_enabled(false);
    extra.set_time_sequence("blueprint", 0);
    if let Some(f) = framing {
        extra
            .log(
                format!("{view_path}/EyeControls3D"),
                &EyeControls3D::new()
                    .with_kind(Eye3DKind::Orbital)
                    .with_position(f32x3(f.position))
                    .with_look_target(f32x3(f.target))
                    .with_eye_up([0.0f32, 0.0, 1.0]),
            )
            .map_err(e)?;
    }
    for entity in HIDDEN_AT_FIRST {
        extra
            .log(
                format!("{view_path}/{}", behavior_path(entity)),
                &EntityBehavior::new().with_visible(false),
            )
            .map_err(e)?;
    }
    extra.flush_blocking().map_err(|e| e.to_string())?;
    msgs.extend(
        caught
            .take()
            .into_iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(id, _) if id == store)),
    );
    Ok((msgs, activation))
}

impl RerunRecorder {
    /// A recorder that will write `path` when the run begins.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RerunRecorder {
            path: path.into(),
            live: None,
            rec: None,
            info: None,
            blueprint_sent: false,
            scalar_paths: FIELDS.iter().map(|f| EntityPath::from(f.path)).collect(),
            scales: None,
            points: Vec::new(),
            ribbon: Vec::new(),
            ribbon_indices: Vec::new(),
            origins: Vec::new(),
            vectors: Vec::new(),
            colors: Vec::new(),
            strains: Vec::new(),
            segment_colors: Vec::new(),
        }
    }

    /// A recorder that streams the run into `link`'s live stream (a viewer,
    /// a server, standard output) instead of a file: the same entities,
    /// timelines and blueprint.
    pub fn live(link: LiveLink) -> Self {
        let mut r = RerunRecorder::new(link.name());
        r.live = Some(link);
        r
    }

    fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Rerun {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    /// An error of the Rerun SDK in words. Its file writer runs on a thread
    /// of its own and passes on only an OS error met while flushing ("…
    /// (os error 28)": said in words); one it met while writing ends the
    /// thread with "shut down prematurely" and nothing more, so a full disk
    /// is then found by probing the file's folder.
    fn sdk_err(&self, e: impl std::fmt::Display) -> RecordError {
        let text = e.to_string();
        let words = crate::output::text_in_words(&text);
        let reason = if words != text || self.live.is_some() {
            words
        } else {
            match crate::output::space_probe(&self.path) {
                Some(io) => format!("{} ({text})", crate::output::in_words(&io)),
                None => text,
            }
        };
        RecordError::Rerun {
            path: self.path.clone(),
            reason,
        }
    }

    fn stream(&self) -> Result<&RecordingStream, RecordError> {
        self.rec
            .as_ref()
            .ok_or_else(|| self.err("the recording was not begun (or is already finished)"))
    }

    /// Sends the blueprint ([`viewer_blueprint`]) once, framing `points`
    /// (the first recorded rod) when there are any.
    fn send_blueprint(&mut self, info: &RunFacts, points: &[DVec3]) -> Result<(), RecordError> {
        if self.blueprint_sent {
            return Ok(());
        }
        let rec = self.stream()?;
        let (msgs, activation) =
            viewer_blueprint(info, framing(points, info)).map_err(|e| self.err(e))?;
        rec.send_blueprint(msgs, activation);
        self.blueprint_sent = true;
        Ok(())
    }

    fn log_static(&self, info: &RunFacts) -> Result<(), RecordError> {
        let rec = self.stream()?;
        rec.log_static("/", &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(|e| self.sdk_err(e))?;
        let s = info.box_side as f32;
        rec.log_static(
            BOX,
            &Boxes3D::from_mins_and_sizes([[0.0f32, 0.0, 0.0]], [[s, s, s]])
                .with_colors([Color::from_rgb(160, 160, 160)]),
        )
        .map_err(|e| self.sdk_err(e))?;
        rec.log_static(SCENE, &TextDocument::new(info.scene_toml.as_str()))
            .map_err(|e| self.sdk_err(e))?;
        // The facts' map, a text component each; the scene TOML is the
        // `scene` document above.
        let mut facts = AnyValues::default();
        for (name, text) in info.texts() {
            if name != TOML_KEY {
                let name =
                    rerun::ComponentIdentifier::try_new(&name).map_err(|e| self.sdk_err(e))?;
                facts = facts.with_component::<rerun::components::Text>(name, [text]);
            }
        }
        rec.log_static(RUN_INFO, &facts)
            .map_err(|e| self.sdk_err(e))?;
        for (path, f) in self.scalar_paths.iter().zip(&FIELDS) {
            if f.recorded(&info.streams, info.closed) && (!f.grid_only || info.fluid_inertia()) {
                let mut style = SeriesLines::new().with_names([series_name(f.quantity)]);
                if let Some(c) = f.color {
                    style = style.with_colors([color(c)]);
                }
                rec.log_static(path.clone(), &style)
                    .map_err(|e| self.sdk_err(e))?;
            }
        }
        Ok(())
    }

    fn log_geometry(&mut self, info: &RunFacts, frame: &Frame) -> Result<(), RecordError> {
        let rod = frame.rod;
        ensure_geometry_finite(&self.path, frame)?;
        let Some(rec) = self.rec.clone() else {
            return Err(self.err("the recording was not begun (or is already finished)"));
        };
        let streams = info.streams;
        if streams.centerline {
            self.points.clear();
            self.points.extend(rod.positions.iter().map(|x| f32x3(*x)));
            if rod.closed {
                // The closing segment M-1 → 0 (readers drop the repeated point).
                self.points.push(f32x3(rod.positions[0]));
            }
            rec.log(
                names::CENTERLINE,
                &LineStrips3D::new([self.points.iter().copied()])
                    .with_colors([color(CENTERLINE_COLOR)]),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        if streams.ribbon {
            let w = info.ribbon_width;
            self.ribbon.clear();
            self.ribbon_indices.clear();
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                self.ribbon.push(f32x3(*x));
                self.ribbon.push(f32x3(*x + w * d.x_axis));
            }
            for k in 0..rod.n_segments() as u32 {
                let a = 2 * k;
                // The closing segment's quad joins the last pair to the first.
                let b = 2 * rod.next(k as usize) as u32;
                self.ribbon_indices.push([a, a + 1, b]);
                self.ribbon_indices.push([a + 1, b + 1, b]);
            }
            let c = RIBBON_COLOR;
            rec.log(
                names::RIBBON,
                &Mesh3D::new(self.ribbon.iter().copied())
                    .with_triangle_indices(self.ribbon_indices.iter().copied())
                    .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(
                        c[0], c[1], c[2], c[3],
                    )),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        if streams.triads {
            let l = info.triad_length;
            self.origins.clear();
            self.vectors.clear();
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                for axis in [d.x_axis, d.y_axis, d.z_axis] {
                    self.origins.push(f32x3(*x));
                    self.vectors.push(f32x3(l * axis));
                }
            }
            if self.colors.len() != self.vectors.len() {
                self.colors = (0..self.vectors.len())
                    .map(|i| color(TRIAD_COLORS[i % 3]))
                    .collect();
            }
            rec.log(
                names::TRIADS,
                &Arrows3D::from_vectors(self.vectors.iter().copied())
                    .with_origins(self.origins.iter().copied())
                    .with_colors(self.colors.iter().copied()),
            )
            .map_err(|e| self.sdk_err(e))?;
            // The sample shown at first: every few points, readable.
            let l = sample_length(info.kernel_width);
            self.origins.clear();
            self.vectors.clear();
            for k in sample_points(rod.positions.len()) {
                let (x, d) = (rod.positions[k], rod.triads[k]);
                for axis in [d.x_axis, d.y_axis, d.z_axis] {
                    self.origins.push(f32x3(x));
                    self.vectors.push(f32x3(l * axis));
                }
            }
            rec.log(
                names::TRIAD_SAMPLE,
                &Arrows3D::from_vectors(self.vectors.iter().copied())
                    .with_origins(self.origins.iter().copied())
                    .with_colors(self.colors[..self.vectors.len()].iter().copied())
                    .with_radii([sample_radius(info.kernel_width) as f32]),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        if streams.centerline {
            let scales = *self
                .scales
                .get_or_insert_with(|| ColorScales::new(&frame.loads.strains, info.kernel_width));
            let m = rod.positions.len();
            for (field, entity) in LineField::ALL
                .into_iter()
                .zip([names::TWIST_DENSITY, names::CURVATURE])
            {
                self.segment_colors.clear();
                self.segment_colors.extend((0..m).map(|k| {
                    let v = point_value(field, &frame.loads.strains, m, rod.closed, k);
                    color(scales.color(field, v))
                }));
                rec.log(
                    entity,
                    &Points3D::new(self.points[..m].iter().copied())
                        .with_colors(self.segment_colors.iter().copied())
                        .with_radii([0.6 * info.kernel_width as f32]),
                )
                .map_err(|e| self.sdk_err(e))?;
            }
        }
        if streams.topology {
            let sites = contact_sites(rod, info.kernel_width);
            rec.log(
                names::CONTACTS,
                &Points3D::new(sites.iter().map(|s| f32x3(contact_point(rod, s))))
                    .with_labels(sites.iter().map(contact_label))
                    .with_colors([color(CONTACT_COLOR)])
                    .with_radii([contact_radius(info.kernel_width) as f32])
                    .with_show_labels(true),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        self.strains.clear();
        self.strains
            .extend(frame.loads.strains.iter().map(|o| f32x3(*o)));
        rec.log(
            STRAINS,
            &AnyValues::default().with_component::<rerun::components::Vector3D>(
                STRAINS_COMPONENT,
                self.strains.iter().copied(),
            ),
        )
        .map_err(|e| self.sdk_err(e))?;
        Ok(())
    }

    fn log_scalars(&self, info: &RunFacts, frame: &Frame) -> Result<(), RecordError> {
        let rec = self.stream()?;
        let row = ScalarRow::of_frame(frame, &info.streams, info.closed);
        for group in [Group::Energies, Group::Diagnostics] {
            let what = if group == Group::Energies {
                "energy"
            } else {
                "diagnostic"
            };
            ensure_finite(
                &self.path,
                frame.step,
                what,
                row.recorded()
                    .filter(|(f, _)| (f.group == Group::Energies) == (group == Group::Energies))
                    .map(|(_, v)| v),
            )?;
        }
        for (path, v) in self.scalar_paths.iter().zip(row.values) {
            if let Some(v) = v {
                rec.log(path.clone(), &Scalars::single(v))
                    .map_err(|e| self.sdk_err(e))?;
            }
        }
        Ok(())
    }
}

impl Recorder for RerunRecorder {
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError> {
        let builder = RecordingStreamBuilder::new(APPLICATION_ID)
            // Ignore the RERUN environment variable: a file was asked for.
            .enabled(true)
            // An explicit id suppresses the automatic properties chunk, which
            // would carry the wall-clock start time.
            .recording_id(rerun::external::re_log_types::RecordingId::random());
        let rec = match &self.live {
            Some(link) => link.stream(builder),
            None => builder.save(&self.path),
        }
        .map_err(|e| self.sdk_err(e))?;
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        rec.send_recording_name(info.scene_name.as_str())
            .map_err(|e| self.sdk_err(e))?;
        self.rec = Some(rec);
        self.info = Some(info.clone());
        self.blueprint_sent = false;
        self.scales = None;
        self.log_static(info)?;
        if !info.streams.geometry() {
            self.send_blueprint(info, &[])?;
        }
        // The static entities (scene, triad length, ...) go to the file
        // first, so that even a killed run's file can be read back.
        self.flush()
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let Some(info) = self.info.clone() else {
            return Err(self.err("record called before begin"));
        };
        {
            let rec = self.stream()?;
            rec.set_time_sequence(TIMELINE_STEP, frame.step as i64);
            rec.set_duration_secs(TIMELINE_TIME, frame.time);
        }
        if frame.drawing && info.streams.geometry() {
            self.send_blueprint(&info, &frame.rod.positions)?;
            self.log_geometry(&info, frame)?;
        }
        if frame.scalars {
            self.log_scalars(&info, frame)?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        match &self.rec {
            Some(rec) => rec.flush_blocking().map_err(|e| self.sdk_err(e)),
            None => Ok(()),
        }
    }

    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError> {
        // A run without geometry frames still gets its layout.
        let blueprint = match self.info.clone() {
            Some(info) if self.rec.is_some() => self.send_blueprint(&info, &[]),
            _ => Ok(()),
        };
        let Some(rec) = self.rec.take() else {
            return Ok(());
        };
        let mut result = blueprint;
        if let Some(error) = &end.error {
            rec.set_time_sequence(TIMELINE_STEP, end.step as i64);
            if end.time.is_finite() {
                rec.set_duration_secs(TIMELINE_TIME, end.time);
            }
            result = result.and(
                rec.log(
                    LOG,
                    &TextLog::new(format!("run stopped: {error}"))
                        .with_level(rerun::TextLogLevel::ERROR),
                )
                .map_err(|e| self.sdk_err(e)),
            );
        }
        let flushed = rec.flush_blocking().map_err(|e| self.sdk_err(e));
        // Dropping the last handle closes the file sink, which writes the footer.
        drop(rec);
        result.and(flushed)
    }

    fn path(&self) -> Option<&Path> {
        self.live.is_none().then_some(self.path.as_path())
    }
}
