//! STL in and out: binary and ASCII reading into a triangle soup, binary writing.
//!
//! Format detection is by size, not by the first word: many binary STLs begin their 80-byte header
//! with the text "solid". A file whose length is exactly `84 + 50 × count` (count = the u32 at byte
//! 80) is binary; otherwise a file that starts with `solid` is ASCII; anything else is refused with
//! the reason (too short, truncated, a PNG, ...). The count is checked against the file length
//! before anything is allocated, so a header promising 4 billion triangles costs nothing.
//!
//! Binary triangles are decoded by `stl_io`'s streaming reader, in parallel chunks (each chunk gets a
//! synthetic header so the reader sees a well-formed file; the real header is never needed).
//! ASCII is parsed here rather than by `stl_io`, because we must report the line of a syntax error
//! and drop (and count) NaN or infinite vertices rather than refuse the whole file.

use super::Soup;
use crate::error::{Error, Result};
use glam::Vec3;
use rayon::prelude::*;
use std::io::{Read, Seek, SeekFrom, Write};

/// Which STL flavour a file was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StlFormat {
    /// 80-byte header, u32 count, 50 bytes per triangle.
    Binary,
    /// `solid … facet normal … outer loop … vertex … endloop endfacet … endsolid`.
    Ascii,
}

/// The triangles of an STL file, with the non-finite ones already dropped.
#[derive(Debug, Clone)]
pub struct StlSoup {
    /// Binary or ASCII.
    pub format: StlFormat,
    /// Three corners per triangle, in file units; the stored normals are ignored (recomputed from
    /// the winding, which is what every consumer of STL trusts).
    pub soup: Soup,
    /// Triangles dropped because a coordinate was NaN or infinite.
    pub nonfinite_dropped: usize,
}

const HEADER_LEN: usize = 80;
const BINARY_PREFIX_LEN: usize = 84;
const BINARY_TRIANGLE_LEN: usize = 50;
/// Triangles decoded per parallel chunk.
const CHUNK_TRIANGLES: usize = 1 << 16;

/// Parses STL bytes (binary or ASCII). Errors name the byte offset or line of the problem; the
/// caller prefixes the path.
pub fn parse_stl(bytes: &[u8]) -> Result<StlSoup> {
    if bytes.is_empty() {
        return Err(Error::input("empty file (0 bytes): not an STL"));
    }
    if let Some(kind) = known_non_stl(bytes) {
        return Err(Error::input(format!("this is {kind}, not an STL file")));
    }
    if bytes.len() >= BINARY_PREFIX_LEN {
        let count = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as u64;
        let expected = BINARY_PREFIX_LEN as u64 + BINARY_TRIANGLE_LEN as u64 * count;
        if expected == bytes.len() as u64 {
            return parse_binary(bytes, count as usize);
        }
        if !looks_like_ascii(bytes) {
            return Err(binary_size_error(bytes.len() as u64, count));
        }
    }
    if looks_like_ascii(bytes) {
        return parse_ascii(bytes);
    }
    Err(Error::input(format!(
        "{} bytes is too short for a binary STL (at least {BINARY_PREFIX_LEN}) and it does not start with \"solid\"",
        bytes.len()
    )))
}

/// Describes the mismatch between a binary header's triangle count and the file length.
fn binary_size_error(len: u64, count: u64) -> Error {
    let expected = BINARY_PREFIX_LEN as u64 + BINARY_TRIANGLE_LEN as u64 * count;
    if expected > len {
        let whole = (len - BINARY_PREFIX_LEN as u64) / BINARY_TRIANGLE_LEN as u64;
        let cut_at = BINARY_PREFIX_LEN as u64 + whole * BINARY_TRIANGLE_LEN as u64;
        Error::input(format!(
            "byte 80: binary STL header promises {count} triangles ({expected} bytes) but the file has {len} bytes: \
             truncated at byte {cut_at}, in triangle {} ({whole} complete)",
            whole + 1
        ))
    } else {
        Error::input(format!(
            "byte 80: binary STL header promises {count} triangles ({expected} bytes) but the file has {len} bytes \
             ({} unexplained bytes after the last triangle)",
            len - expected
        ))
    }
}

/// Recognises a few common files that get renamed to `.stl` by mistake.
fn known_non_stl(bytes: &[u8]) -> Option<&'static str> {
    const MAGICS: &[(&[u8], &str)] = &[
        (b"\x89PNG\r\n\x1a\n", "a PNG image"),
        (b"\xff\xd8\xff", "a JPEG image"),
        (b"PK\x03\x04", "a ZIP archive (3MF files are ZIP archives)"),
        (b"%PDF", "a PDF document"),
        (b"ply\n", "a PLY mesh (convert it to STL or OBJ)"),
        (b"ply\r\n", "a PLY mesh (convert it to STL or OBJ)"),
    ];
    MAGICS.iter().find(|(magic, _)| bytes.starts_with(magic)).map(|(_, kind)| *kind)
}

/// True when the file begins (after white space) with the word `solid` and has no NUL byte in its
/// first kilobyte, i.e. reads as text.
fn looks_like_ascii(bytes: &[u8]) -> bool {
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    let head = &bytes[..bytes.len().min(1024)];
    bytes[start..].starts_with(b"solid") && !head.contains(&0)
}

/// A reader that presents one chunk of a binary STL as a complete file: a synthetic 84-byte prefix
/// (zero header, the chunk's triangle count) followed by the chunk's triangle bytes.
struct ChunkReader<'a> {
    prefix: [u8; BINARY_PREFIX_LEN],
    body: &'a [u8],
    pos: usize,
}

impl<'a> ChunkReader<'a> {
    fn new(body: &'a [u8]) -> Self {
        let mut prefix = [0u8; BINARY_PREFIX_LEN];
        let count = (body.len() / BINARY_TRIANGLE_LEN) as u32;
        prefix[HEADER_LEN..].copy_from_slice(&count.to_le_bytes());
        Self { prefix, body, pos: 0 }
    }
    fn len(&self) -> usize {
        BINARY_PREFIX_LEN + self.body.len()
    }
}

impl Read for ChunkReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let src: &[u8] = if self.pos < BINARY_PREFIX_LEN {
            &self.prefix[self.pos..]
        } else if self.pos < self.len() {
            &self.body[self.pos - BINARY_PREFIX_LEN..]
        } else {
            &[]
        };
        let n = src.len().min(buf.len());
        buf[..n].copy_from_slice(&src[..n]);
        self.pos += n;
        Ok(n)
    }
}

impl Seek for ChunkReader<'_> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let target = match to {
            SeekFrom::Start(p) => p as i64,
            SeekFrom::Current(d) => self.pos as i64 + d,
            SeekFrom::End(d) => self.len() as i64 + d,
        };
        if target < 0 {
            return Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, "seek before start"));
        }
        self.pos = target as usize;
        Ok(self.pos as u64)
    }
}

/// Decodes `count` binary triangles (the length has been checked), dropping non-finite ones.
fn parse_binary(bytes: &[u8], count: usize) -> Result<StlSoup> {
    let body = &bytes[BINARY_PREFIX_LEN..BINARY_PREFIX_LEN + count * BINARY_TRIANGLE_LEN];
    let chunks: Vec<Result<(Vec<[Vec3; 3]>, usize)>> = body
        .par_chunks(CHUNK_TRIANGLES * BINARY_TRIANGLE_LEN)
        .enumerate()
        .map(|(chunk_index, chunk)| decode_chunk(chunk, chunk_index * CHUNK_TRIANGLES))
        .collect();
    let mut soup = Vec::with_capacity(count);
    let mut nonfinite_dropped = 0;
    for chunk in chunks {
        let (tris, dropped) = chunk?;
        soup.extend_from_slice(&tris);
        nonfinite_dropped += dropped;
    }
    Ok(StlSoup { format: StlFormat::Binary, soup, nonfinite_dropped })
}

/// Decodes one chunk of binary triangles with `stl_io`; `first` is the index of its first triangle.
fn decode_chunk(chunk: &[u8], first: usize) -> Result<(Vec<[Vec3; 3]>, usize)> {
    let mut reader = ChunkReader::new(chunk);
    let triangles = stl_io::create_stl_reader(&mut reader)
        .map_err(|e| Error::input(format!("byte {}: {e}", BINARY_PREFIX_LEN + first * BINARY_TRIANGLE_LEN)))?;
    let mut out = Vec::with_capacity(chunk.len() / BINARY_TRIANGLE_LEN);
    let mut dropped = 0;
    for (i, t) in triangles.enumerate() {
        let t = t.map_err(|e| {
            Error::input(format!(
                "byte {}: triangle {}: {e}",
                BINARY_PREFIX_LEN + (first + i) * BINARY_TRIANGLE_LEN,
                first + i
            ))
        })?;
        let v = t.vertices.map(|p| Vec3::from_array(p.0));
        if v.iter().all(|p| p.is_finite()) {
            out.push(v);
        } else {
            dropped += 1;
        }
    }
    Ok((out, dropped))
}

/// States of the ASCII grammar, each naming what the next line must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AsciiState {
    Solid,
    FacetOrEnd,
    OuterLoop,
    Vertex(u8),
    EndLoop,
    EndFacet,
}

impl AsciiState {
    fn expected(self) -> &'static str {
        match self {
            AsciiState::Solid => "\"solid [name]\"",
            AsciiState::FacetOrEnd => "\"facet normal NX NY NZ\" or \"endsolid\"",
            AsciiState::OuterLoop => "\"outer loop\"",
            AsciiState::Vertex(_) => "\"vertex X Y Z\"",
            AsciiState::EndLoop => "\"endloop\"",
            AsciiState::EndFacet => "\"endfacet\"",
        }
    }
}

/// Parses ASCII STL with line-numbered errors; several `solid` blocks in one file are accepted.
fn parse_ascii(bytes: &[u8]) -> Result<StlSoup> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        Error::input(format!("line {line}: not text (invalid UTF-8): not an ASCII STL"))
    })?;
    let mut soup = Vec::new();
    let mut nonfinite_dropped = 0;
    let mut state = AsciiState::Solid;
    let mut corners = [Vec3::ZERO; 3];
    let mut finite = true;
    let mut last_line = 0;
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        last_line = line_no;
        let mut words = raw.split_ascii_whitespace();
        let Some(first) = words.next() else { continue };
        let bad = |what: &str| {
            let shown: String = raw.trim().chars().take(60).collect();
            Error::input(format!("line {line_no}: expected {what}, found {shown:?}"))
        };
        state = match (state, first) {
            (AsciiState::Solid, "solid") => AsciiState::FacetOrEnd,
            (AsciiState::FacetOrEnd, "facet") => {
                if words.next() != Some("normal") {
                    return Err(bad(state.expected()));
                }
                // The stored normal is ignored, but it must still be three numbers.
                read_three(&mut words).ok_or_else(|| bad(state.expected()))?;
                finite = true;
                AsciiState::OuterLoop
            }
            (AsciiState::FacetOrEnd, "endsolid") => AsciiState::Solid,
            (AsciiState::OuterLoop, "outer") if words.next() == Some("loop") => AsciiState::Vertex(0),
            (AsciiState::Vertex(k), "vertex") => {
                let p = read_three(&mut words).ok_or_else(|| bad(state.expected()))?;
                finite &= p.is_finite();
                corners[k as usize] = p;
                if k == 2 {
                    AsciiState::EndLoop
                } else {
                    AsciiState::Vertex(k + 1)
                }
            }
            (AsciiState::EndLoop, "endloop") => AsciiState::EndFacet,
            (AsciiState::EndFacet, "endfacet") => {
                if finite {
                    soup.push(corners);
                } else {
                    nonfinite_dropped += 1;
                }
                AsciiState::FacetOrEnd
            }
            _ => return Err(bad(state.expected())),
        };
        if matches!(state, AsciiState::OuterLoop | AsciiState::EndFacet | AsciiState::Solid | AsciiState::FacetOrEnd)
            && words.next().is_some()
            && !matches!(first, "solid" | "endsolid")
        {
            return Err(bad("the end of the line"));
        }
    }
    match state {
        // A missing final "endsolid" after complete facets is common and harmless.
        AsciiState::Solid | AsciiState::FacetOrEnd => Ok(StlSoup { format: StlFormat::Ascii, soup, nonfinite_dropped }),
        other => {
            Err(Error::input(format!("line {last_line}: file ends inside a facet (expected {})", other.expected())))
        }
    }
}

/// Reads exactly three numbers (NaN and infinities parse; the caller decides) and nothing more.
fn read_three<'a>(words: &mut impl Iterator<Item = &'a str>) -> Option<Vec3> {
    let mut v = [0f32; 3];
    for c in &mut v {
        *c = words.next()?.parse().ok()?;
    }
    if words.next().is_some() {
        return None;
    }
    Some(Vec3::from_array(v))
}

/// Writes `soup` as binary STL (normals from the winding) with `stl_io`'s writer.
pub fn write_binary_stl<W: Write>(out: &mut W, soup: &[[Vec3; 3]]) -> std::io::Result<()> {
    let triangles = soup.iter().map(|t| stl_io::Triangle {
        normal: stl_io::Normal::new(super::face_normal(t[0], t[1], t[2]).to_array()),
        vertices: t.map(|p| stl_io::Vertex::new(p.to_array())),
    });
    stl_io::write_stl(out, triangles)
}

/// Writes `soup` as ASCII STL (used by tests and for small hand-inspectable files).
pub fn write_ascii_stl<W: Write>(out: &mut W, soup: &[[Vec3; 3]]) -> std::io::Result<()> {
    writeln!(out, "solid edgelit")?;
    for t in soup {
        let n = super::face_normal(t[0], t[1], t[2]);
        writeln!(out, "  facet normal {} {} {}", n.x, n.y, n.z)?;
        writeln!(out, "    outer loop")?;
        for p in t {
            writeln!(out, "      vertex {} {} {}", p.x, p.y, p.z)?;
        }
        writeln!(out, "    endloop")?;
        writeln!(out, "  endfacet")?;
    }
    writeln!(out, "endsolid edgelit")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(z: f32) -> [Vec3; 3] {
        [Vec3::new(0.0, 0.0, z), Vec3::new(1.0, 0.0, z), Vec3::new(0.0, 1.0, z)]
    }

    fn binary(soup: &[[Vec3; 3]]) -> Vec<u8> {
        let mut out = Vec::new();
        write_binary_stl(&mut out, soup).unwrap();
        out
    }

    #[test]
    fn binary_round_trip_even_with_solid_header() {
        let soup: Vec<_> = (0..1000).map(|i| tri(i as f32)).collect();
        let mut bytes = binary(&soup);
        bytes[..6].copy_from_slice(b"solid ");
        let parsed = parse_stl(&bytes).unwrap();
        assert_eq!(parsed.format, StlFormat::Binary);
        assert_eq!(parsed.soup, soup);
    }

    #[test]
    fn binary_chunks_keep_order_across_chunk_borders() {
        let n = CHUNK_TRIANGLES * 2 + 17;
        let soup: Vec<_> = (0..n).map(|i| tri(i as f32)).collect();
        let parsed = parse_stl(&binary(&soup)).unwrap();
        assert_eq!(parsed.soup.len(), n);
        assert_eq!(parsed.soup, soup);
    }

    #[test]
    fn ascii_round_trip() {
        let soup = vec![tri(0.5), tri(-2.25)];
        let mut text = Vec::new();
        write_ascii_stl(&mut text, &soup).unwrap();
        let parsed = parse_stl(&text).unwrap();
        assert_eq!(parsed.format, StlFormat::Ascii);
        assert_eq!(parsed.soup, soup);
    }

    #[test]
    fn huge_count_in_small_file_is_refused_before_allocating() {
        let mut bytes = vec![0u8; 1024];
        bytes[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = parse_stl(&bytes).unwrap_err();
        assert!(err.message.contains("promises 4294967295 triangles"), "{}", err.message);
        assert!(err.message.contains("truncated at byte 1034") || err.message.contains("truncated"), "{}", err.message);
    }

    #[test]
    fn truncated_mid_triangle_names_the_triangle() {
        let soup: Vec<_> = (0..10).map(|i| tri(i as f32)).collect();
        let bytes = binary(&soup);
        let cut = &bytes[..84 + 50 * 4 + 20];
        let err = parse_stl(cut).unwrap_err();
        assert_eq!(
            err.message,
            "byte 80: binary STL header promises 10 triangles (584 bytes) but the file has 304 bytes: \
             truncated at byte 284, in triangle 5 (4 complete)"
        );
    }

    #[test]
    fn ascii_syntax_error_reports_line() {
        let text = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\nvertex 0 1 0\n";
        let err = parse_stl(text.as_bytes()).unwrap_err();
        assert_eq!(err.message, "line 5: expected \"vertex X Y Z\", found \"vertex 1 0\"");
    }

    #[test]
    fn ascii_nan_triangles_are_dropped_and_counted() {
        let text = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
                    facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n";
        let parsed = parse_stl(text.as_bytes()).unwrap();
        assert_eq!(parsed.soup.len(), 1);
        assert_eq!(parsed.nonfinite_dropped, 1);
    }

    #[test]
    fn binary_nonfinite_triangles_are_dropped_and_counted() {
        let mut soup: Vec<_> = (0..5).map(|i| tri(i as f32)).collect();
        soup[1][2].x = f32::NAN;
        soup[3][0].z = f32::INFINITY;
        let parsed = parse_stl(&binary(&soup)).unwrap();
        assert_eq!(parsed.nonfinite_dropped, 2);
        assert_eq!(parsed.soup, vec![soup[0], soup[2], soup[4]]);
    }

    #[test]
    fn empty_and_png_are_refused() {
        assert!(parse_stl(b"").unwrap_err().message.contains("empty"));
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.resize(300, 7);
        assert_eq!(parse_stl(&png).unwrap_err().message, "this is a PNG image, not an STL file");
    }
}
