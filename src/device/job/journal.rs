//! The journal of a job and the resume plan it gives.
//!
//! The journal (`JOB.journal.json`) holds the last line known *completed*, the last line
//! acknowledged, the last position and why the job stopped; it carries the job's fingerprint
//! (FNV-1a hash and byte size of its text, and its line count) so that a journal only ever
//! resumes the job it was written for. It is written durably (temp file, fsync, rename, folder
//! fsync). [`resume_plan`] turns it into the lines of a resumed job: laser off, a move to the end
//! point of the completed line, units, distance mode, coolant, power mode, S and feed restored,
//! then the rest of the job. Segments that were in flight are burned again; none is skipped.

use super::model::ModalState;
use crate::device::grbl::streamer::{classify, JobLine};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The journal of a job: what is known done, durably on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Journal {
    /// The job file as given.
    pub job: String,
    /// FNV-1a 64 of the job text (hex): a journal only resumes the job it was written for.
    pub job_hash: String,
    /// Job lines that are sent (comments and empty lines excluded).
    pub job_lines: usize,
    /// Size of the job text, bytes (0 in journals written before it was recorded).
    #[serde(default)]
    pub job_bytes: usize,
    /// Last line of the file known completed (0: none). Resuming starts after it.
    pub completed_line: usize,
    /// Last line of the file acknowledged (possibly still in the planner when written).
    pub acked_line: usize,
    /// Last line of the file written to the controller: after a lost link the machine may have
    /// run on up to it on its own (0 in journals written before it was recorded).
    #[serde(default)]
    pub sent_line: usize,
    /// Last reported machine position, mm.
    pub position: Option<[f64; 3]>,
    /// Machine state at the last write.
    pub state: String,
    /// True when the whole job completed.
    pub finished: bool,
    /// Why the job stopped, if it did.
    pub reason: Option<String>,
    /// The first file line whose burn is suspect (the position watch saw the machine where the
    /// job never goes after it): a resume redoes everything from there, even if acknowledged.
    #[serde(default)]
    pub suspect_from: Option<usize>,
}

impl Journal {
    /// Reads a journal. Errors (exit 2) name the file.
    pub fn load(path: &Path) -> Result<Journal> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(format!("{}: cannot read journal: {e}", path.display())))?;
        serde_json::from_str(&text).map_err(|e| Error::input(format!("{}: not a job journal: {e}", path.display())))
    }

    /// Writes it durably: temp file + fsync + rename, then fsync of the folder.
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("journal serialises");
        write_atomic(path, |w| w.write_all(&json))?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// FNV-1a 64 of `text`, hex.
pub fn job_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The default journal path: `JOB.journal.json` next to the job.
pub fn default_journal_path(job: &Path) -> PathBuf {
    let name = job.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "job".into());
    job.with_file_name(format!("{name}.journal.json"))
}

/// The lines to stream when resuming after `journal`'s completed line, and the file line number
/// each stands for: the restore preamble (numbered as the completed line) then the rest.
/// Errors (exit 2): the journal is for another job, or the job uses offsets the journal cannot follow.
pub fn resume_plan(all: &[JobLine], job_text: &str, journal: &Journal) -> Result<Vec<JobLine>> {
    if journal.job_hash != job_hash(job_text) || (journal.job_bytes != 0 && journal.job_bytes != job_text.len()) {
        return Err(Error::input(format!(
            "--resume: the journal was written for another job than this one ({}: hash {}, {} bytes; this job: hash {}, {} bytes)",
            journal.job,
            journal.job_hash,
            journal.job_bytes,
            job_hash(job_text),
            job_text.len()
        )));
    }
    if journal.job_lines != all.len() {
        return Err(Error::input(format!(
            "--resume: the journal counts {} job lines, this job has {}",
            journal.job_lines,
            all.len()
        )));
    }
    let last = all.last().map_or(0, |l| l.number);
    if journal.completed_line > last || journal.acked_line > last {
        return Err(Error::input(format!(
            "--resume: the journal's completed line {} (acknowledged {}) lies beyond the job's last line {last}",
            journal.completed_line, journal.acked_line
        )));
    }
    let done = match journal.suspect_from {
        Some(s) => journal.completed_line.min(s.saturating_sub(1)),
        None => journal.completed_line,
    };
    let mut state = ModalState::default();
    for l in all.iter().take_while(|l| l.number <= done) {
        state.apply(&l.send).map_err(|e| Error::input(format!("--resume: line {}: {e}", l.number)))?;
    }
    let mut out: Vec<JobLine> = state
        .restore_lines()
        .into_iter()
        .map(|send| JobLine { number: done, text: format!("(resume) {send}"), kind: classify(&send), send })
        .collect();
    out.extend(all.iter().filter(|l| l.number > done).cloned());
    Ok(out)
}
