//! The operator's whole job up to the machine: scan → repair → simplify → quad → pattern → plan →
//! G-code, each stage's result written into one run folder, with a report of every stage and its
//! share of the time. Streaming (the last step of `edgelit run`) is [`crate::device::job`]'s.
//!
//! Output files are written atomically as each stage finishes; `job.gcode` and `report.json` are
//! removed first, so a run that fails part-way never leaves a job from an earlier run looking like
//! the result of this one.

use crate::error::{Context, Result};
use crate::gcode::{build_job, GcodeOptions, Job, JobSettings};
use crate::mesh::load::save_mesh;
use crate::mesh::obj::write_obj;
use crate::mesh::Mesh;
use crate::output::write_atomic;
use crate::pattern::{save_svg, Pattern};
use crate::plate_quality::{plate_quality, PlateQuality};
use crate::view::{make_pattern, mesh_stages, MeshStageOptions, MeshStages, PatternOptions, PatternReport};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// Removes every file of an earlier run (each stage's output, the job, report, journal and
    /// burn render), so that a run failing at any stage leaves none that could pass for its own
    /// result; missing ones are fine.
    pub fn remove_stale(&self) {
        let every = [
            &self.repaired,
            &self.quads,
            &self.pattern,
            &self.preview,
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
        stages.quads = crate::view::field_wireframe(&stages.triangles, stages.frame.up, &options.mesh.quad)?;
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
    let views_stage = || -> Result<(f64, Value)> {
        let t = Instant::now();
        let views = crate::view::candidates::candidate_views_reusing(
            &stages.quads,
            &stages.triangles,
            &pattern_options,
            Some((&pattern, &pattern_report)),
        )
        .context("views")?;
        crate::view::candidates::save_views_sheet(&files.views, &views, options.pattern.plate_mm)
            .context("views.png")?;
        Ok((t.elapsed().as_secs_f64(), serde_json::to_value(&views).expect("views serialise")))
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

/// Writes `report.json` (pretty, atomically).
pub fn write_report(path: &Path, report: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(report).expect("report serialises");
    write_atomic(path, |w| w.write_all(text.as_bytes())).context("report.json")
}
