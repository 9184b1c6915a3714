//! Every byte the simulated firmware prints is formatted here (as `grbl/report.c` does for the
//! real one): responses, alarms, feedback messages, `$G`/`$#`/`$I`/help, and status reports.

/// The welcome line printed after power-up and after every reset (an empty line first).
pub const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";
/// `$I` version line (empty build-info string unless `$I=` stored one).
pub const VERSION: &str = "1.1h.20190830";
/// Reply to `$`.
pub const HELP: &str =
    "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\n";

/// Feedback message texts (`report_feedback_message`).
pub mod msg {
    /// After a critical alarm.
    pub const RESET_TO_CONTINUE: &str = "Reset to continue";
    /// Boot or reset into the Alarm state.
    pub const ALARM_LOCK: &str = "'$H'|'$X' to unlock";
    /// `$X` in Alarm.
    pub const UNLOCKED: &str = "Caution: Unlocked";
    /// `$C` on.
    pub const ENABLED: &str = "Enabled";
    /// `$C` off.
    pub const DISABLED: &str = "Disabled";
    /// Safety door opened.
    pub const CHECK_DOOR: &str = "Check Door";
    /// M2/M30.
    pub const PGM_END: &str = "Pgm End";
    /// `$RST=`.
    pub const RESTORE_DEFAULTS: &str = "Restoring defaults";
    /// `$SLP`.
    pub const SLEEPING: &str = "Sleeping";
}

/// `[MSG:text]\r\n`.
pub fn feedback(text: &str) -> String {
    format!("[MSG:{text}]\r\n")
}

/// `ok\r\n` or `error:N\r\n` for a status code (0 = ok).
pub fn status(code: u8) -> String {
    if code == 0 {
        "ok\r\n".to_string()
    } else {
        format!("error:{code}\r\n")
    }
}

/// `ALARM:N\r\n`.
pub fn alarm(code: u8) -> String {
    format!("ALARM:{code}\r\n")
}

/// GRBL's `printFloat`: a `-` for any negative value (so -0.0001 prints `-0.000`), then the
/// magnitude rounded half-up to `decimals` places.
pub fn format_float(n: f64, decimals: usize) -> String {
    if !n.is_finite() {
        return "0".to_string();
    }
    let neg = n < 0.0;
    let scale = 10f64.powi(decimals as i32);
    let scaled = (n.abs() * scale + 0.5).floor();
    let int = (scaled / scale).floor();
    let frac = scaled - int * scale;
    let mut s = String::new();
    if neg {
        s.push('-');
    }
    s.push_str(&format!("{}", int as u64));
    if decimals > 0 {
        s.push('.');
        s.push_str(&format!("{:0width$}", frac as u64, width = decimals));
    }
    s
}

/// `x,y,z` with 3 decimals (`report_util_axis_values`, mm).
pub fn axis_values(v: [f64; 3]) -> String {
    format!(
        "{},{},{}",
        format_float(v[0], 3),
        format_float(v[1], 3),
        format_float(v[2], 3)
    )
}

/// The machine state word of a status report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateWord {
    /// `Idle`
    Idle,
    /// `Run`
    Run,
    /// `Hold:0` (complete, true) or `Hold:1` (decelerating, false).
    Hold(bool),
    /// `Jog`
    Jog,
    /// `Alarm`
    Alarm,
    /// `Door:N`
    Door(u8),
    /// `Check`
    Check,
    /// `Home`
    Home,
    /// `Sleep`
    Sleep,
}

impl StateWord {
    /// The text as it appears after `<`.
    pub fn text(self) -> String {
        match self {
            StateWord::Idle => "Idle".into(),
            StateWord::Run => "Run".into(),
            StateWord::Hold(done) => format!("Hold:{}", if done { 0 } else { 1 }),
            StateWord::Jog => "Jog".into(),
            StateWord::Alarm => "Alarm".into(),
            StateWord::Door(n) => format!("Door:{n}"),
            StateWord::Check => "Check".into(),
            StateWord::Home => "Home".into(),
            StateWord::Sleep => "Sleep".into(),
        }
    }
}

/// What a `?` report shows; which optional fields appear is decided by the caller (the counters
/// live in the machine state).
#[derive(Clone, Debug, PartialEq)]
pub struct StatusFields {
    /// State word.
    pub state: StateWord,
    /// Machine position, mm.
    pub mpos: [f64; 3],
    /// Work coordinate offset, mm.
    pub wco: [f64; 3],
    /// `$10` mask.
    pub mask: u8,
    /// (planner blocks free, rx bytes free), shown with `$10` bit 1.
    pub buffer: (usize, usize),
    /// Realtime feed, mm/min.
    pub feed: f64,
    /// Realtime spindle/laser S.
    pub speed: f64,
    /// Print `WCO:`.
    pub show_wco: bool,
    /// Print `Ov:` (and `A:` when something is on).
    pub show_ov: bool,
    /// Overrides in percent: feed, rapid, spindle.
    pub ov: (u8, u8, u8),
    /// Accessory letters (`S`, `C`, `F`), empty when all off.
    pub accessories: String,
}

/// `<State|MPos:..|Bf:..|FS:..|WCO:..|Ov:..|A:..>\r\n` in the firmware's emission order.
pub fn status_report(f: &StatusFields) -> String {
    let mut s = format!("<{}", f.state.text());
    if f.mask & 1 != 0 {
        s.push_str(&format!("|MPos:{}", axis_values(f.mpos)));
    } else {
        let w = [
            f.mpos[0] - f.wco[0],
            f.mpos[1] - f.wco[1],
            f.mpos[2] - f.wco[2],
        ];
        s.push_str(&format!("|WPos:{}", axis_values(w)));
    }
    if f.mask & 2 != 0 {
        s.push_str(&format!("|Bf:{},{}", f.buffer.0, f.buffer.1));
    }
    s.push_str(&format!(
        "|FS:{},{}",
        format_float(f.feed, 0),
        format_float(f.speed, 0)
    ));
    if f.show_wco {
        s.push_str(&format!("|WCO:{}", axis_values(f.wco)));
    }
    if f.show_ov {
        s.push_str(&format!("|Ov:{},{},{}", f.ov.0, f.ov.1, f.ov.2));
        if !f.accessories.is_empty() {
            s.push_str(&format!("|A:{}", f.accessories));
        }
    }
    s.push_str(">\r\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_like_grbl() {
        assert_eq!(format_float(0.0, 3), "0.000");
        assert_eq!(format_float(-0.0001, 3), "-0.000");
        assert_eq!(format_float(10.0005, 3), "10.001");
        assert_eq!(format_float(24000.0, 3), "24000.000");
        assert_eq!(format_float(177.6, 0), "178");
        assert_eq!(format_float(-1.5, 1), "-1.5");
    }

    #[test]
    fn status_report_field_order() {
        let f = StatusFields {
            state: StateWord::Hold(false),
            mpos: [1.0, 2.5, 0.0],
            wco: [0.0; 3],
            mask: 3,
            buffer: (15, 128),
            feed: 1000.0,
            speed: 500.0,
            show_wco: true,
            show_ov: true,
            ov: (100, 100, 100),
            accessories: "C".into(),
        };
        assert_eq!(
            status_report(&f),
            "<Hold:1|MPos:1.000,2.500,0.000|Bf:15,128|FS:1000,500|WCO:0.000,0.000,0.000|Ov:100,100,100|A:C>\r\n"
        );
    }
}
