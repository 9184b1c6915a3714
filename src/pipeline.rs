//! The pipeline's entry points, readable in one file: the mesh stages a scan goes through
//! ([`mesh_stages`]: fuse, repair, simplify, frame, quad), the input of the pattern stage from a
//! file ([`load_pattern_input`], [`pattern_from_file`]), and the operator's whole job up to the
//! machine ([`prepare`]: scan → repair → simplify → quad → pattern → plan → G-code, each stage's
//! result written into one run folder, with a report of every stage and its share of the time).
//! Streaming (the last step of `edgelit run`) is [`crate::device::job`]'s. The pattern options as
//! the command line and the operator's page give them are [`flags`]'.
//!
//! Output files are written atomically as each stage finishes; `job.gcode` and `report.json` are
//! removed first, so a run that fails part-way never leaves a job from an earlier run looking like
//! the result of this one.

pub mod flags;

use crate::error::{Context, Result};
use crate::gcode::{build_job, GcodeOptions, Job, JobSettings};
use crate::mesh::frame::{find_frame, FrameOptions, SubjectFrame};
use crate::mesh::fuse::{fuse, needs_fusion, FuseNeed, FuseOptions, FuseReport};
use crate::mesh::load::{load_mesh, read_input_file, save_mesh, LoadOptions};
use crate::mesh::obj::{parse_obj, write_obj};
use crate::mesh::quad::{quadrangulate, AxisChoice, GridChoice, QuadOptions, QuadReport, WrapKind};
use crate::mesh::repair::{repair, RepairOptions, RepairReport};
use crate::mesh::simplify::{simplify, Goal, Method, SimplifyOptions, SimplifyReport};
use crate::mesh::{Mesh, QuadMesh};
use crate::output::write_atomic;
use crate::pattern::{save_svg, Pattern};
use crate::plate_quality::{plate_quality, PlateQuality};
use crate::view::lines::Style;
use crate::view::{make_pattern, PatternOptions, PatternReport};
use glam::DVec3;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of [`mesh_stages`].
#[derive(Debug, Clone, PartialEq)]
pub struct MeshStageOptions {
    /// Degenerate-triangle repair (defaults: 2°, 0.01 mm).
    pub repair: RepairOptions,
    /// Simplification before the quad conversion (default: the paper's edge-length merging to
    /// [`DEFAULT_FACES`] faces); `None` keeps the repaired scan as it is.
    pub simplify: Option<SimplifyOptions>,
    /// Quad conversion: default wrap, [`DEFAULT_QUADS`] quads.
    pub quad: QuadOptions,
    /// Volumetric fusion before repair (`--fuse`, default auto) and its options.
    pub fuse: FuseMode,
    /// Voxel, hole size and budget of the fusion.
    pub fuse_options: FuseOptions,
}

/// When [`mesh_stages`] fuses the scan first (`--fuse on|off|auto`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FuseMode {
    /// Fuse when [`needs_fusion`] says the scan needs it (pieces or holes).
    #[default]
    Auto,
    /// Always fuse.
    On,
    /// Never fuse.
    Off,
}

/// Quads the scan-to-pattern path aims for (the issue: 2,500).
pub const DEFAULT_QUADS: u32 = 2_500;

/// Faces a scan is simplified to before the quad conversion (the paper's production run: ~20,000).
pub const DEFAULT_FACES: usize = 20_000;

impl Default for MeshStageOptions {
    fn default() -> Self {
        Self {
            repair: RepairOptions::default(),
            simplify: Some(SimplifyOptions::new(Method::Merge, Goal::TargetFaces(DEFAULT_FACES))),
            quad: QuadOptions { grid: GridChoice::TargetQuads(DEFAULT_QUADS), ..QuadOptions::default() },
            fuse: FuseMode::Auto,
            fuse_options: FuseOptions::default(),
        }
    }
}

/// The inputs of [`make_pattern`] made from a scan, with the stages' reports.
#[derive(Debug, Clone)]
pub struct MeshStages {
    /// The repaired and simplified triangle mesh: the surface the quads were projected onto and
    /// hidden lines are tested against.
    pub triangles: Mesh,
    /// The quad wireframe.
    pub quads: QuadMesh,
    /// What repair did.
    pub repair: RepairReport,
    /// What simplification did (`None` when it was skipped or the scan was already small enough).
    pub simplify: Option<SimplifyReport>,
    /// What the quad conversion did.
    pub quad: QuadReport,
    /// The subject's up and front, found on the simplified mesh.
    pub frame: SubjectFrame,
    /// What the fusion did (`None` when it did not run).
    pub fuse: Option<FuseReport>,
    /// The auto-mode verdict (`None` with `--fuse on|off`).
    pub fuse_need: Option<FuseNeed>,
    /// Wall time of each stage, seconds: `fuse`, `repair`, `simplify`, `frame`, `quad`.
    pub seconds: Vec<(&'static str, f64)>,
}

/// The mesh stages a scan goes through before [`make_pattern`]: fusion (by `options.fuse`; see
/// [`crate::mesh::fuse`]), repair, simplification to about
/// [`DEFAULT_FACES`] faces (skipped when the repaired scan is no larger), then the quad conversion
/// to about [`DEFAULT_QUADS`] quads. Errors name the stage.
pub fn mesh_stages(scan: Mesh, options: &MeshStageOptions) -> Result<MeshStages> {
    let t = Instant::now();
    let fuse_need = (options.fuse == FuseMode::Auto).then(|| needs_fusion(&scan));
    let (mut scan, fuse_report) = match (options.fuse, &fuse_need) {
        (FuseMode::On, _) | (FuseMode::Auto, Some(FuseNeed { fuse: true, .. })) => {
            let (fused, report) = fuse(&scan, &options.fuse_options).context("fuse")?;
            (fused, Some(report))
        }
        _ => (scan, None),
    };
    let fuse_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let repair_report = repair(&mut scan, &options.repair);
    let simplify_options = options.simplify.filter(|opts| needs_simplify(&scan, opts));
    let mut seconds = vec![("fuse", fuse_seconds), ("repair", t.elapsed().as_secs_f64())];
    let t = Instant::now();
    let (mesh, simplify_report) = match simplify_options {
        Some(opts) => {
            let (m, r) = simplify(&scan, &opts).context("simplify")?;
            (m, Some(r))
        }
        None => (scan, None),
    };
    seconds.push(("simplify", t.elapsed().as_secs_f64()));
    // The subject's frame: its up is the quad stage's guide axis unless one was given.
    let t = Instant::now();
    let frame = find_frame(&mesh, &FrameOptions::default());
    let mut quad_options = options.quad.clone();
    if quad_options.axis == AxisChoice::Auto && quad_options.wrap != WrapKind::Plane && frame.warning.is_none() {
        quad_options.axis = AxisChoice::Given(frame.up);
    }
    seconds.push(("frame", t.elapsed().as_secs_f64()));
    let t = Instant::now();
    let quad = quadrangulate(&mesh, &quad_options).context("quad")?;
    seconds.push(("quad", t.elapsed().as_secs_f64()));
    Ok(MeshStages {
        triangles: mesh,
        quads: quad.mesh,
        repair: repair_report,
        simplify: simplify_report,
        quad: quad.report,
        frame,
        fuse: fuse_report,
        fuse_need,
        seconds,
    })
}

/// The wireframe `--style field` draws (issue 23): the field method's quads of the scan's
/// surface ([`crate::mesh::quad::field`]) at the quad stage's count, aligned with principal
/// curvature where the surface is clearly anisotropic and with the subject's `up` elsewhere.
pub fn field_wireframe(triangles: &Mesh, up: DVec3, quad: &QuadOptions) -> Result<QuadMesh> {
    use crate::mesh::quad::field::{field_quads, Density, FieldOptions, MIN_TARGET_QUADS};
    let target = match quad.grid {
        GridChoice::TargetQuads(n) => n,
        GridChoice::Cells { u, v } => u.saturating_mul(v),
        GridChoice::Auto => DEFAULT_QUADS,
    };
    // The mesh stages' simplification can leave a few fins (edges of three triangles) on raw
    // scans: the field leaves those triangles out rather than refusing the scan.
    let options = FieldOptions {
        density: Density::TargetQuads(target.max(MIN_TARGET_QUADS)),
        up,
        drop_nonmanifold: true,
        ..FieldOptions::default()
    };
    Ok(field_quads(triangles, &options).context("quad (field)")?.mesh)
}

/// For `--style field` on a scan, swaps the grid's quads of `input` for [`field_wireframe`]'s.
pub fn use_style_quads(input: &mut PatternInput, style: Style, quad: &QuadOptions) -> Result<()> {
    if style == Style::Field && input.kind == "scan" {
        let up = input.frame.as_ref().map_or(DVec3::Z, |f| f.up);
        input.quads = field_wireframe(&input.triangles, up, quad)?;
    }
    Ok(())
}

/// Whether `opts` would reduce `mesh` at all (a target at or above its size is a no-op).
fn needs_simplify(mesh: &Mesh, opts: &SimplifyOptions) -> bool {
    match opts.goal {
        Goal::TargetFaces(n) => mesh.faces.len() > n,
        Goal::EdgeThreshold(_) => true,
    }
}

/// What an input file became.
#[derive(Debug, Clone)]
pub struct PatternInput {
    /// The wireframe.
    pub quads: QuadMesh,
    /// The surface for hidden lines.
    pub triangles: Mesh,
    /// `quad-obj` or `scan`.
    pub kind: &'static str,
    /// The mesh stages' reports, for a scan.
    pub stages: Option<(RepairReport, QuadReport)>,
    /// The subject's frame the mesh stages found, for a scan.
    pub frame: Option<SubjectFrame>,
    /// What the fusion did, for a scan that was fused.
    pub fuse: Option<FuseReport>,
}

/// Reads `path` for [`make_pattern`]: an OBJ with quad faces is the wireframe (its faces split into
/// triangles are the surface); any other mesh (STL, or an OBJ of triangles) is a scan and goes
/// through [`mesh_stages`]. Units as [`load_mesh`]. `axis` is the guide axis for the quad stage.
pub fn load_pattern_input(path: &Path, load: &LoadOptions, stages: &MeshStageOptions) -> Result<PatternInput> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        let bytes = read_input_file(path)?;
        let mut data = parse_obj(&bytes).context(path.display())?;
        if !data.quads.is_empty() {
            let (lo, hi) = data
                .points
                .iter()
                .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                    (lo.min(p.as_dvec3()), hi.max(p.as_dvec3()))
                });
            let diagonal = if lo.is_finite() { (hi - lo).length() } else { 0.0 };
            let factor = load.units.resolve(diagonal).mm_per_unit();
            for p in &mut data.points {
                *p *= factor;
            }
            let quads = QuadMesh { points: data.points.clone(), quads: data.quads.clone() };
            let triangles = data.into_mesh();
            return Ok(PatternInput { quads, triangles, kind: "quad-obj", stages: None, frame: None, fuse: None });
        }
    }
    let loaded = load_mesh(path, load)?;
    let s = mesh_stages(loaded.mesh, stages).context(path.display())?;
    Ok(PatternInput {
        quads: s.quads,
        triangles: s.triangles,
        kind: "scan",
        stages: Some((s.repair, s.quad)),
        frame: Some(s.frame),
        fuse: s.fuse,
    })
}

/// The pattern of a mesh file with these options: [`load_pattern_input`] then [`make_pattern`]
/// (the guide axis of `options.up`, if given, is also the quad stage's axis). For a quad OBJ the
/// surface is its own quads, so the chord allowance of the hidden-line test is turned off.
pub fn pattern_from_file(
    path: &Path,
    load: &LoadOptions,
    options: &PatternOptions,
) -> Result<(Pattern, PatternReport)> {
    pattern_from_file_fused(path, load, options, FuseMode::Auto).map(|(pattern, report, _)| (pattern, report))
}

/// [`pattern_from_file`] with the fusion of a scan chosen by `fuse` (its default voxel from the
/// plate of `options`, no Hausdorff measurement); also returns the fusion's report when it ran.
pub fn pattern_from_file_fused(
    path: &Path,
    load: &LoadOptions,
    options: &PatternOptions,
    fuse: FuseMode,
) -> Result<(Pattern, PatternReport, Option<FuseReport>)> {
    let mut stages = MeshStageOptions { fuse, ..MeshStageOptions::default() };
    stages.fuse_options.plate_mm = options.plate_mm;
    stages.fuse_options.hausdorff_samples = 0;
    if let Some(up) = options.up {
        stages.quad.axis = AxisChoice::Given(up);
    }
    let mut input = load_pattern_input(path, load, &stages)?;
    use_style_quads(&mut input, options.lines.style, &stages.quad)?;
    let mut options = options.clone();
    if input.kind == "quad-obj" {
        options.hidden.chord_factor = 0.0;
    }
    if options.subject.is_none() {
        options.subject = input.frame.clone();
    }
    let (pattern, report) = make_pattern(&input.quads, &input.triangles, &options).context(path.display())?;
    Ok((pattern, report, input.fuse))
}

/// What the pipeline is told, each stage's options in one place.
#[derive(Debug, Clone)]
pub struct PipelineOptions {
    /// Repair, simplification and quad conversion.
    pub mesh: MeshStageOptions,
    /// View, hidden lines, outline, plate.
    pub pattern: PatternOptions,
    /// Machine and material.
    pub settings: JobSettings,
    /// Stroke-order improvement budget (ms).
    pub plan_budget_ms: u64,
}

/// The files of one run, inside its folder.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// The folder.
    pub dir: PathBuf,
    /// The repaired and simplified mesh the quads came from.
    pub repaired: PathBuf,
    /// The quad wireframe.
    pub quads: PathBuf,
    /// The plate pattern.
    pub pattern: PathBuf,
    /// The lit-lamp preview.
    pub preview: PathBuf,
    /// The sheet of candidate views.
    pub views: PathBuf,
    /// The G-code program.
    pub job: PathBuf,
    /// Every stage's report.
    pub report: PathBuf,
    /// The streaming journal.
    pub journal: PathBuf,
    /// The simulated plate as burned (embedded mock only).
    pub burn: PathBuf,
}

impl RunFiles {
    /// The standard file names inside `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            repaired: dir.join("repaired.stl"),
            quads: dir.join("quads.obj"),
            pattern: dir.join("pattern.svg"),
            preview: dir.join("preview.png"),
            views: dir.join("views.png"),
            job: dir.join("job.gcode"),
            report: dir.join("report.json"),
            journal: dir.join("journal.json"),
            burn: dir.join("burn.png"),
        }
    }
}

impl RunFiles {
    /// Removes every file of an earlier run (each stage's output, the candidate views sheet, the
    /// job, report, journal and burn render), so that a run failing at any stage leaves none that could pass for its own
    /// result; missing ones are fine.
    pub fn remove_stale(&self) {
        let every = [
            &self.repaired,
            &self.quads,
            &self.pattern,
            &self.preview,
            &self.views,
            &self.job,
            &self.report,
            &self.journal,
            &self.burn,
        ];
        for stale in every {
            let _ = std::fs::remove_file(stale);
        }
    }
}

/// What the pipeline produced.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The mesh stages' output and reports.
    pub stages: MeshStages,
    /// The plate pattern and its report.
    pub pattern: (Pattern, PatternReport),
    /// The program and its report.
    pub job: Job,
    /// How the plate will look ([`crate::plate_quality`]).
    pub quality: PlateQuality,
    /// The report of every stage (`report.json` before streaming), with `timings` in seconds.
    pub report: Value,
}

/// Runs every stage from `scan` (already loaded, in mm) to `job.gcode`, writing the files of
/// [`RunFiles`] as it goes. Errors carry the stage's name (`quad: ...`).
pub fn prepare(scan: Mesh, source: &str, files: &RunFiles, options: &PipelineOptions) -> Result<Prepared> {
    std::fs::create_dir_all(&files.dir)
        .map_err(|e| crate::Error::input(format!("{}: cannot create the output folder: {e}", files.dir.display())))?;
    files.remove_stale();
    let mut timings = serde_json::Map::new();
    let timed = |timings: &mut serde_json::Map<String, Value>, name: &str, t: Instant| {
        timings.insert(name.to_string(), json!(t.elapsed().as_secs_f64()));
    };

    let t = Instant::now();
    let mut stages = mesh_stages(scan, &options.mesh)?;
    timed(&mut timings, "mesh_stages", t);
    // `--style field` draws the field method's quads (issue 23) instead of the U/V grid's.
    if options.pattern.lines.style == crate::view::lines::Style::Field {
        let t = Instant::now();
        stages.quads = field_wireframe(&stages.triangles, stages.frame.up, &options.mesh.quad)?;
        timed(&mut timings, "quad_field", t);
    }
    for (name, secs) in &stages.seconds {
        timings.insert(name.to_string(), json!(secs));
    }
    // The files of one stage are written while the next stage computes (two cores: the writes
    // wait on the disk, the stages on the CPU); each side's own time goes into `timings`.
    let write_meshes = || -> Result<f64> {
        let t = Instant::now();
        save_mesh(&files.repaired, &stages.triangles).context("repaired.stl")?;
        write_atomic(&files.quads, |w| write_obj(w, &stages.quads.points, &stages.quads.quads)).context("quads.obj")?;
        Ok(t.elapsed().as_secs_f64())
    };
    // The subject's frame found by the mesh stages decides the view.
    let mut pattern_options = options.pattern.clone();
    pattern_options.subject.get_or_insert_with(|| stages.frame.clone());
    let pattern_stage = || {
        let t = Instant::now();
        make_pattern(&stages.quads, &stages.triangles, &pattern_options)
            .context("pattern")
            .map(|r| (r, t.elapsed().as_secs_f64()))
    };
    let (meshes_written, patterned) = rayon::join(write_meshes, pattern_stage);
    timings.insert("write_meshes".into(), json!(meshes_written?));
    let ((pattern, pattern_report), pattern_secs) = patterned?;
    timings.insert("pattern".into(), json!(pattern_secs));
    let o = &options.pattern.outline;
    let quality = plate_quality(&pattern, pattern_report.tab_mm, o.offset_mm, o.kerf_mm);

    let write_pattern = || -> Result<f64> {
        let t = Instant::now();
        save_svg(&files.pattern, &pattern, options.pattern.plate_mm).context("pattern.svg")?;
        crate::preview::save_lamp_png(
            &files.preview,
            &pattern,
            options.pattern.plate_mm,
            pattern_report.tab_mm,
            &crate::preview::LampOptions { mirrored: options.pattern.mirror, ..Default::default() },
        )
        .context("preview.png")?;
        Ok(t.elapsed().as_secs_f64())
    };
    let plan_stage = || {
        let t = Instant::now();
        let job_options = GcodeOptions {
            source: source.to_string(),
            plan: crate::plan::PlanOptions { budget_ms: options.plan_budget_ms, ..Default::default() },
            plate_height_mm: Some(options.pattern.plate_mm[1]),
        };
        build_job(&pattern, &options.settings, &job_options).context("gcode").map(|j| (j, t.elapsed().as_secs_f64()))
    };
    // The candidate views for the operator, drawn beside the plan; the plate just made is the
    // candidate of its own view. The sheet's views (name, directions, score, chosen) go into the
    // report in the sheet's order.
    let views_stage = || {
        let t = Instant::now();
        save_views(&files.views, &stages, &pattern_options, (&pattern, &pattern_report))
            .map(|views| (t.elapsed().as_secs_f64(), views))
    };
    let ((pattern_written, planned), views_written) =
        rayon::join(|| rayon::join(write_pattern, plan_stage), views_stage);
    let (views_secs, views) = views_written?;
    timings.insert("views".into(), json!(views_secs));
    timings.insert("write_pattern".into(), json!(pattern_written?));
    let (job, plan_secs) = planned?;
    timings.insert("plan_gcode".into(), json!(plan_secs));
    let t = Instant::now();
    write_atomic(&files.job, |w| {
        for l in &job.lines {
            w.write_all(l.as_bytes())?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })
    .context("job.gcode")?;
    timed(&mut timings, "write_job", t);

    let report = json!({
        "source": source,
        "files": {
            "repaired": files.repaired.display().to_string(),
            "quads": files.quads.display().to_string(),
            "pattern": files.pattern.display().to_string(),
            "preview": files.preview.display().to_string(),
            "views": files.views.display().to_string(),
            "job": files.job.display().to_string(),
        },
        "fuse": stages.fuse,
        "fuse_auto": stages.fuse_need,
        "plate_quality": quality,
        "repair": stages.repair,
        "simplify": stages.simplify,
        "quad": stages.quad,
        "pattern": pattern_report,
        "view_dir": pattern_report.view_dir,
        "up_dir": pattern_report.up_dir,
        "front_source": pattern_report.front_source,
        "up_source": pattern_report.up_source,
        "symmetry_error": pattern_report.symmetry_error,
        "confidence": pattern_report.confidence,
        "views": views,
        "gcode": job.report,
        "timings": Value::Object(timings),
    });
    write_report(&files.report, &report)?;
    Ok(Prepared { stages, pattern: (pattern, pattern_report), job, quality, report })
}

/// Draws the sheet of candidate views of `stages` under `options` into `path` (views.png), the
/// plate `made` (pattern and report, from the same meshes and options) standing for its own view,
/// and returns the sheet's views (name, directions, score, chosen) as the report's `views`, in
/// the sheet's order. `prepare` and the operator's page (after a style or plate change) use it.
pub fn save_views(
    path: &Path,
    stages: &MeshStages,
    options: &PatternOptions,
    made: (&Pattern, &PatternReport),
) -> Result<Value> {
    let views = crate::view::candidates::candidate_views_reusing(&stages.quads, &stages.triangles, options, Some(made))
        .context("views")?;
    crate::view::candidates::save_views_sheet(path, &views, options.plate_mm).context("views.png")?;
    Ok(serde_json::to_value(&views).expect("views serialise"))
}

/// Writes `report.json` (pretty, atomically).
pub fn write_report(path: &Path, report: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(report).expect("report serialises");
    write_atomic(path, |w| w.write_all(text.as_bytes())).context("report.json")
}
