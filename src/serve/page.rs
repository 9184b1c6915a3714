//! The page and its assets, built into the binary (no CDN, no JavaScript build step): one HTML
//! file, one script, one style sheet, and the login form used when the server has a token.

/// The operator's page.
pub const HTML: &str = include_str!("page.html");
/// Its script (plain browser JavaScript).
pub const JS: &str = include_str!("page.js");
/// Its style sheet.
pub const CSS: &str = include_str!("page.css");
/// The login form (servers with `--token`).
pub const LOGIN: &str = include_str!("login.html");
/// The login form after a wrong token.
pub const LOGIN_FAILED: &str = concat!(include_str!("login.html"), "<p class=\"bad\">Wrong token.</p>");
