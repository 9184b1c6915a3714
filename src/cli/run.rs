//! `edgelit run SCAN`: scan to lamp in one command — every stage with its defaults, the files of
//! each stage in one folder, a summary and a confirmation, then the job streamed to the laser (or,
//! without `--port`, to the embedded simulated engraver, which also renders the burned plate).

use super::mesh_args::MeshInputArgs;
use super::send::ModeArg;
use super::Outcome;
use edgelit::calibrate::cut_model::{write_burn_png, CutModel, DEFAULT_LASER_WATTS};
use edgelit::device::job::{welcome_timeout, JobOutcome, ProgressStyle, RunOptions};
use edgelit::device::link::LinkSpec;
use edgelit::error::{Context, Error, Result};
use edgelit::gcode::JobSettings;
use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::mesh::load::load_mesh;
use edgelit::pipeline::flags::PatternFlags;
use edgelit::pipeline::MeshStageOptions;
use edgelit::pipeline::{prepare, write_report, PipelineOptions, RunFiles};
use edgelit::profile::Profile;
use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;

/// Arguments of `edgelit run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scan (STL or OBJ); omit with `--demo`.
    #[arg(required_unless_present = "demo")]
    pub scan: Option<PathBuf>,
    /// Use the built-in demo scan (a synthetic bust with scanner defects) instead of a file.
    #[arg(long, conflicts_with = "scan")]
    pub demo: bool,
    /// Where to stream: a serial device, tcp://HOST:PORT, or `mock`; omitted: the embedded
    /// simulated engraver (as fast as possible), which also writes burn.png.
    #[arg(long, value_name = "PATH|tcp://HOST:PORT|mock")]
    pub port: Option<String>,
    /// Machine profile: a name or a `.toml` path.
    #[arg(long, value_name = "NAME|PATH", default_value = edgelit::profile::DEFAULT_PROFILE)]
    pub profile: String,
    /// Material of the profile.
    #[arg(long, value_name = "NAME", default_value = edgelit::profile::DEFAULT_MATERIAL)]
    pub material: String,
    /// Look for profiles in this folder first.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Output folder (default `./edgelit-out/<scan name>/`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Stream without asking (without a terminal and without --yes, run stops after the files).
    #[arg(long, short = 'y')]
    pub yes: bool,
    /// Also measure the simplification error (Hausdorff distance; slower).
    #[arg(long)]
    pub measure_error: bool,
    /// Faces the scan is simplified to before the quad conversion.
    #[arg(long, value_name = "N", default_value_t = 20_000,
          value_parser = super::limits::count::<usize, { super::limits::FACES }>)]
    pub faces: usize,
    /// Quads of the wireframe.
    #[arg(long, value_name = "N", default_value_t = edgelit::pipeline::DEFAULT_QUADS,
          value_parser = super::limits::count::<u32, { super::limits::QUADS }>)]
    pub quads: u32,
    /// Stroke-order improvement budget, ms.
    #[arg(long, value_name = "MS", default_value_t = edgelit::plan::DEFAULT_BUDGET_MS,
          value_parser = super::limits::count::<u64, { super::limits::PLAN_BUDGET_MS }>)]
    pub plan_budget_ms: u64,
    /// Flow control: character counting (default) or send-response.
    #[arg(long, value_enum, default_value_t = ModeArg::Count)]
    pub mode: ModeArg,
    #[command(flatten)]
    pub pattern: PatternFlags,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Fuse the scan's overlapping passes, holes and floaters into one surface first: auto (when
    /// the scan needs it), on, off.
    #[arg(long, value_enum, default_value = "auto")]
    pub fuse: edgelit::pipeline::FuseMode,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `run`.
pub fn run(args: Args) -> Result<Outcome> {
    let start = std::time::Instant::now();
    if args.faces < edgelit::mesh::simplify::MIN_TARGET_FACES {
        return Err(Error::input(format!(
            "--faces must be at least {}, got {}",
            edgelit::mesh::simplify::MIN_TARGET_FACES,
            args.faces
        )));
    }
    let link_spec = args.port.as_deref().map(LinkSpec::parse).transpose()?;
    let profile = Profile::load(&args.profile, args.profile_dir.as_deref())?;
    let settings = JobSettings::from_profile(&profile, &args.material)?;
    let material = profile.material(&args.material)?.clone();
    let pattern_options = args.pattern.options()?;
    pattern_options.validate()?;

    // The run folder first: whatever fails from here on, no job of an earlier run in it may pass
    // for the result of this one.
    let name = match &args.scan {
        Some(path) => path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scan".into()),
        None => "demo".to_string(),
    };
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("edgelit-out").join(&name));
    let files = RunFiles::in_dir(&dir);
    files.remove_stale();

    // The scan: a file, or the built-in demo bust.
    let t = std::time::Instant::now();
    let (scan, source) = match &args.scan {
        Some(path) => {
            let loaded = load_mesh(path, &args.mesh.load_options()?).context("load")?;
            edgelit::mesh::load::require_triangles(path, &loaded).context("load")?;
            (loaded.mesh, path.display().to_string())
        }
        None => {
            let (mesh, _) = demo_scan(&DemoOptions::default());
            // As a scanner delivers it: an STL soup, welded again.
            (edgelit::mesh::weld::weld_exact(&mesh.to_soup()), "built-in demo scan".to_string())
        }
    };
    let load_seconds = t.elapsed().as_secs_f64();

    let mut mesh = MeshStageOptions::default();
    if let Some(s) = mesh.simplify.as_mut() {
        s.goal = edgelit::mesh::simplify::Goal::TargetFaces(args.faces);
    }
    mesh.quad.grid = edgelit::mesh::quad::GridChoice::TargetQuads(args.quads);
    mesh.fuse = args.fuse;
    mesh.fuse_options.plate_mm = pattern_options.plate_mm;
    mesh.fuse_options.quads = args.quads;
    // The fusion's Hausdorff measurement reads the whole scan again: only with --measure-error.
    if !args.measure_error {
        mesh.fuse_options.hausdorff_samples = 0;
    }
    if let Some(up) = pattern_options.up {
        mesh.quad.axis = edgelit::mesh::quad::AxisChoice::Given(up);
    }
    let options = PipelineOptions { mesh, pattern: pattern_options, settings, plan_budget_ms: args.plan_budget_ms };
    let scan_for_error = args.measure_error.then(|| scan.clone());
    let mut prepared = prepare(scan, &source, &files, &options)?;
    prepared.report["timings"]["load"] = load_seconds.into();
    if let Some(original) = scan_for_error {
        let t = std::time::Instant::now();
        let h = edgelit::mesh::simplify::hausdorff::hausdorff(
            &original,
            &prepared.stages.triangles,
            &edgelit::mesh::simplify::hausdorff::HausdorffOptions::default(),
        );
        prepared.report["hausdorff_mm"] = h.hausdorff_mm.into();
        prepared.report["timings"]["hausdorff"] = t.elapsed().as_secs_f64().into();
    }
    prepared.report["timings"]["to_gcode"] = start.elapsed().as_secs_f64().into();
    write_report(&files.report, &prepared.report)?;

    let job = &prepared.job.report;
    let pattern = &prepared.pattern.1;
    let target = args.port.clone().unwrap_or_else(|| "the embedded simulated engraver".to_string());
    let mut human = format!(
        "{source}: {} faces -> {} quads; engrave {:.0} mm, cut {:.0} mm in {} strokes; about {} on {} / {}\n\
         plate {}x{} mm at scale {:.3}; preview {}; views {}\nfiles in {}",
        prepared.stages.triangles.faces.len(),
        prepared.stages.quads.quads.len(),
        job.engrave_mm,
        job.cut_mm,
        job.strokes,
        format_duration(job.est_seconds),
        profile.name,
        material.name,
        pattern.plate_mm[0],
        pattern.plate_mm[1],
        pattern.scale,
        files.preview.display(),
        files.views.display(),
        files.dir.display(),
    );
    human.push_str(&super::fuse::quality_lines(&prepared.quality, prepared.stages.fuse.as_ref()));
    if let Some(why) = refusal_to_stream(args.yes, &human, &target)? {
        human.push_str(&format!(
            "\nnot streamed: {why}; job.gcode is ready (edgelit send {} --port ...)",
            files.job.display()
        ));
        let mut json = prepared.report;
        json["streamed"] = false.into();
        return Ok(Outcome::ok(json, human));
    }

    let text = prepared.job.text();
    super::send::check_before_open(&files.job.display().to_string(), &text, &profile)?;
    let spec = link_spec.unwrap_or(LinkSpec::Mock);
    let job_options = RunOptions {
        mode: args.mode.streamer_mode(),
        journal: Some(files.journal.clone()),
        job_label: files.job.display().to_string(),
        progress: ProgressStyle::auto(),
        welcome_timeout: welcome_timeout(&profile),
        ..RunOptions::default()
    };
    let stream = super::send::run_with_operator_controls(&text, &profile, &spec, job_options).context("send")?;
    if let Some(mock) = &stream.mock {
        let m = CutModel::for_machine(&profile, material.thickness_mm, DEFAULT_LASER_WATTS);
        write_burn_png(&files.burn, &mock.burns, &profile, &m)?;
        prepared.report["files"]["burn"] = files.burn.display().to_string().into();
        prepared.report["mock"] = serde_json::to_value(&mock.summary).expect("summary serialises");
    }
    prepared.report["stream"] = serde_json::to_value(&stream).expect("report serialises");
    prepared.report["files"]["journal"] = files.journal.display().to_string().into();
    prepared.report["streamed"] = true.into();
    write_report(&files.report, &prepared.report)?;
    let completed = stream.outcome == JobOutcome::Completed;
    human.push_str(&format!(
        "\nstreamed to {target}: {} ({}/{} lines, {:.1} s){}",
        if completed { "completed" } else { "NOT completed" },
        stream.lines_acked,
        stream.lines_total,
        stream.seconds,
        stream
            .reason
            .as_ref()
            .map(|r| format!(
                "\nreason: {r}\nresume: edgelit send {} --port {} --resume {}",
                files.job.display(),
                args.port.as_deref().unwrap_or("mock"),
                files.journal.display()
            ))
            .unwrap_or_default()
    ));
    if stream.mock.is_some() {
        human.push_str(&format!("\nsimulated plate: {}", files.burn.display()));
    }
    Ok(Outcome { json: prepared.report, human, exit_code: if completed { 0 } else { 3 } })
}

/// Whether a job may go to a laser: with `yes`, or when a terminal is there to ask on and the
/// answer is yes. `None` to go on, else why not (for the report).
pub(crate) fn refusal_to_stream(yes: bool, summary: &str, target: &str) -> Result<Option<&'static str>> {
    if yes {
        return Ok(None);
    }
    if !(std::io::stdin().is_terminal() && std::io::stderr().is_terminal()) {
        return Ok(Some("no terminal to confirm on (pass --yes)"));
    }
    Ok((!ask(summary, target)?).then_some("not confirmed"))
}

/// Shows the summary and asks on the terminal whether to stream; true for y/yes.
fn ask(summary: &str, target: &str) -> Result<bool> {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{summary}");
    let _ = write!(err, "Stream the job to {target} now? [y/N] ");
    let _ = err.flush();
    let mut answer = String::new();
    std::io::stdin().lock().read_line(&mut answer).map_err(|e| Error::other(format!("reading the answer: {e}")))?;
    Ok(matches!(answer.trim().to_ascii_lowercase().as_str(), "y" | "yes"))
}

/// `1 h 02 min`, `3 min 20 s`, `45 s`.
fn format_duration(seconds: f64) -> String {
    let s = seconds.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}
