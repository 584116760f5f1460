//! The Moving AI grid benchmark formats (`.map` and `.scen`).
//!
//! `.map`: `type octile`, `height H`, `width W`, `map`, then H rows of W characters; row 0
//! is the top, x is the column. `.`, `G`, `S` are passable; `@`, `O`, `T`, `W` are blocked
//! (`W` is water, which a robot that cannot enter it treats as blocked).
//!
//! `.scen`: `version 1`, then one problem per line, tab-separated:
//! `bucket map width height start_x start_y goal_x goal_y optimal_length`. Optimal lengths
//! use sqrt(2) diagonals and no corner cutting.
//!
//! Every malformed line is reported as `file:line: message`.
//!
//! ```
//! use planner::movingai::{parse_map, parse_scen};
//! let map = parse_map("t.map", "type octile\nheight 2\nwidth 3\nmap\n..@\n.T.\n").unwrap();
//! assert_eq!((map.width, map.height), (3, 2));
//! assert!(map.blocked(2, 0) && map.blocked(1, 1) && !map.blocked(0, 0));
//! let scen = parse_scen("t.scen", "version 1\n0\tt.map\t3\t2\t0\t0\t0\t1\t1\n").unwrap();
//! assert_eq!(scen[0].goal, (0, 1));
//! ```

use std::path::Path;

use crate::grid::{Grid, MAX_CELLS};
use crate::{Error, Result};

/// A parsed `.map` file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovingAiMap {
    /// Columns (x).
    pub width: u32,
    /// Rows (y; row 0 is the file's first map row).
    pub height: u32,
    /// Row-major, `true` = blocked.
    pub cells: Vec<bool>,
}

impl MovingAiMap {
    /// Whether (x, y) is blocked; out of range counts as blocked.
    pub fn blocked(&self, x: u32, y: u32) -> bool {
        if x >= self.width || y >= self.height {
            return true;
        }
        self.cells
            .get(y as usize * self.width as usize + x as usize)
            .copied()
            .unwrap_or(true)
    }

    /// A grid with one wall per blocked cell (cell (x, y) = column x, row y; 1 m cells).
    pub fn to_grid(&self) -> Result<Grid> {
        let mut g = Grid::with_size(self.width, self.height, 1.0)?;
        for (i, &b) in self.cells.iter().enumerate() {
            if b {
                g.set_wall(i as u32, true);
            }
        }
        g.take_changes();
        Ok(g)
    }

    /// Writes the map in `.map` syntax (`.` and `@`).
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "type octile\nheight {}\nwidth {}\nmap\n",
            self.height, self.width
        );
        for row in self.cells.chunks(self.width.max(1) as usize) {
            s.extend(row.iter().map(|&b| if b { '@' } else { '.' }));
            s.push('\n');
        }
        s
    }
}

/// One `.scen` problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// 1-based line number in the `.scen` file.
    pub line: usize,
    /// The benchmark's bucket (problems of similar optimal length share one).
    pub bucket: u32,
    /// The `.map` file name, as written in the `.scen` file.
    pub map: String,
    /// Width of the map the problem was made for, cells.
    pub width: u32,
    /// Height of the map the problem was made for, cells.
    pub height: u32,
    /// Start cell (column, row), within `width` x `height`.
    pub start: (u32, u32),
    /// Goal cell (column, row), within `width` x `height`.
    pub goal: (u32, u32),
    /// Optimal path length, cells (sqrt(2) diagonals, no corner cutting; >= 0).
    pub optimal: f64,
}

fn perr(file: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Parse {
        file: file.to_string(),
        line,
        message: message.into(),
    }
}

fn header_value(file: &str, line_no: usize, line: Option<&str>, key: &str) -> Result<u32> {
    let line = line.ok_or_else(|| perr(file, line_no, format!("missing `{key} N` line")))?;
    let mut it = line.split_whitespace();
    match (it.next(), it.next(), it.next()) {
        (Some(k), Some(v), None) if k == key => {
            v.parse::<u32>().ok().filter(|&n| n > 0).ok_or_else(|| {
                perr(
                    file,
                    line_no,
                    format!("`{key}` must be a positive integer, found `{v}`"),
                )
            })
        }
        _ => Err(perr(
            file,
            line_no,
            format!("expected `{key} N`, found `{line}`"),
        )),
    }
}

/// Parses `.map` text; `file` names the source in errors.
pub fn parse_map(file: &str, text: &str) -> Result<MovingAiMap> {
    let mut lines = text.lines().map(|l| l.trim_end_matches('\r'));
    let first = lines.next();
    match first.map(|l| l.split_whitespace().collect::<Vec<_>>()) {
        Some(v) if v == ["type", "octile"] => {}
        _ => {
            return Err(perr(
                file,
                1,
                format!("expected `type octile`, found `{}`", first.unwrap_or("")),
            ))
        }
    }
    let height = header_value(file, 2, lines.next(), "height")?;
    let width = header_value(file, 3, lines.next(), "width")?;
    if u64::from(width) * u64::from(height) > MAX_CELLS {
        return Err(perr(
            file,
            3,
            format!("map of {width} x {height} cells is too large"),
        ));
    }
    match lines.next() {
        Some(l) if l.trim() == "map" => {}
        other => {
            return Err(perr(
                file,
                4,
                format!("expected `map`, found `{}`", other.unwrap_or("end of file")),
            ))
        }
    }
    let mut cells = Vec::with_capacity(width as usize * height as usize);
    for row in 0..height as usize {
        let line_no = 5 + row;
        let line = lines
            .next()
            .ok_or_else(|| perr(file, line_no, format!("missing map row {row} of {height}")))?;
        let mut n = 0usize;
        for (col, ch) in line.chars().enumerate() {
            let b = match ch {
                '.' | 'G' | 'S' => false,
                '@' | 'O' | 'T' | 'W' => true,
                _ => {
                    return Err(perr(
                        file,
                        line_no,
                        format!("bad map character `{ch}` at column {col}"),
                    ))
                }
            };
            if col < width as usize {
                cells.push(b);
            }
            n += 1;
        }
        if n != width as usize {
            return Err(perr(
                file,
                line_no,
                format!("row {row} has {n} characters, expected {width}"),
            ));
        }
    }
    for (i, l) in lines.enumerate() {
        if !l.trim().is_empty() {
            return Err(perr(
                file,
                5 + height as usize + i,
                "unexpected text after the last map row",
            ));
        }
    }
    Ok(MovingAiMap {
        width,
        height,
        cells,
    })
}

/// Parses `.scen` text; `file` names the source in errors.
pub fn parse_scen(file: &str, text: &str) -> Result<Vec<Problem>> {
    let mut lines = text.lines().map(|l| l.trim_end_matches('\r')).enumerate();
    match lines.next() {
        Some((_, l))
            if matches!(
                l.split_whitespace().collect::<Vec<_>>()[..],
                ["version", "1" | "1.0"]
            ) => {}
        other => {
            return Err(perr(
                file,
                1,
                format!(
                    "expected `version 1`, found `{}`",
                    other.map_or("end of file", |x| x.1)
                ),
            ))
        }
    }
    let mut out = Vec::new();
    for (i, l) in lines {
        let line = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = if l.contains('\t') {
            l.split('\t').collect()
        } else {
            l.split_whitespace().collect()
        };
        if f.len() != 9 {
            return Err(perr(
                file,
                line,
                format!("expected 9 tab-separated fields, found {}", f.len()),
            ));
        }
        let int = |k: usize, name: &str| -> Result<u32> {
            f[k].trim()
                .parse::<u32>()
                .map_err(|_| perr(file, line, format!("bad {name} `{}`", f[k])))
        };
        let optimal: f64 = f[8]
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| perr(file, line, format!("bad optimal length `{}`", f[8])))?;
        let p = Problem {
            line,
            bucket: int(0, "bucket")?,
            map: f[1].trim().to_string(),
            width: int(2, "width")?,
            height: int(3, "height")?,
            start: (int(4, "start x")?, int(5, "start y")?),
            goal: (int(6, "goal x")?, int(7, "goal y")?),
            optimal,
        };
        for (what, (x, y)) in [("start", p.start), ("goal", p.goal)] {
            if x >= p.width || y >= p.height {
                return Err(perr(
                    file,
                    line,
                    format!("{what} ({x}, {y}) outside {} x {}", p.width, p.height),
                ));
            }
        }
        out.push(p);
    }
    Ok(out)
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        file: path.display().to_string(),
        source,
    })
}

/// Loads a `.map` file.
pub fn load_map(path: &Path) -> Result<MovingAiMap> {
    parse_map(&path.display().to_string(), &read(path)?)
}

/// Loads a `.scen` file.
pub fn load_scen(path: &Path) -> Result<Vec<Problem>> {
    parse_scen(&path.display().to_string(), &read(path)?)
}

/// Writes problems in `.scen` syntax (optimal with 8 decimals).
pub fn scen_to_text(problems: &[Problem]) -> String {
    let mut s = String::from("version 1\n");
    for p in problems {
        s.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.8}\n",
            p.bucket, p.map, p.width, p.height, p.start.0, p.start.1, p.goal.0, p.goal.1, p.optimal
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_line(r: Result<impl std::fmt::Debug>) -> (usize, String) {
        match r {
            Err(Error::Parse { line, message, .. }) => (line, message),
            other => panic!("expected parse error, got {other:?}"),
        }
    }

    #[test]
    fn map_errors_carry_lines() {
        assert_eq!(err_line(parse_map("m", "type tile\n")).0, 1);
        assert_eq!(err_line(parse_map("m", "type octile\nheight x\n")).0, 2);
        assert_eq!(
            err_line(parse_map("m", "type octile\nheight 2\nwidth 0\n")).0,
            3
        );
        assert_eq!(
            err_line(parse_map("m", "type octile\nheight 2\nwidth 2\nmop\n")).0,
            4
        );
        assert_eq!(
            err_line(parse_map(
                "m",
                "type octile\nheight 2\nwidth 2\nmap\n..\n.\n"
            ))
            .0,
            6
        );
        assert_eq!(
            err_line(parse_map("m", "type octile\nheight 2\nwidth 2\nmap\n..\n")).0,
            6
        );
        let (l, m) = err_line(parse_map(
            "m",
            "type octile\nheight 2\nwidth 2\nmap\n.x\n..\n",
        ));
        assert_eq!(l, 5);
        assert!(m.contains("`x`"));
        assert_eq!(
            err_line(parse_map(
                "m",
                "type octile\nheight 1\nwidth 2\nmap\n..\n..\n"
            ))
            .0,
            6
        );
        let e = parse_map("f.map", "type tile\n").unwrap_err().to_string();
        assert!(e.starts_with("f.map:1:"), "{e}");
    }

    #[test]
    fn map_accepts_all_terrain_and_crlf() {
        let m = parse_map(
            "m",
            "type octile\r\nheight 1\r\nwidth 7\r\nmap\r\n.GS@OTW\r\n",
        )
        .unwrap();
        assert_eq!(m.cells, vec![false, false, false, true, true, true, true]);
        let again = parse_map("m", &m.to_text()).unwrap();
        assert_eq!(again, m);
    }

    #[test]
    fn scen_errors_carry_lines() {
        assert_eq!(err_line(parse_scen("s", "version 2\n")).0, 1);
        assert_eq!(
            err_line(parse_scen("s", "version 1\n0\tm\t3\t3\t0\t0\t1\n")).0,
            2
        );
        assert_eq!(
            err_line(parse_scen(
                "s",
                "version 1\n\n0\tm\t3\t3\t0\t0\t1\t1\tabc\n"
            ))
            .0,
            3
        );
        assert_eq!(
            err_line(parse_scen("s", "version 1\n0\tm\t3\t3\t0\t-1\t1\t1\t1\n")).0,
            2
        );
        assert_eq!(
            err_line(parse_scen("s", "version 1\n0\tm\t3\t3\t0\t3\t1\t1\t1\n")).0,
            2
        );
        assert_eq!(
            err_line(parse_scen("s", "version 1\n0\tm\t3\t3\t0\t0\t1\t1\tNaN\n")).0,
            2
        );
    }

    #[test]
    fn scen_round_trip() {
        let p = vec![Problem {
            line: 2,
            bucket: 3,
            map: "a.map".into(),
            width: 10,
            height: 12,
            start: (1, 2),
            goal: (9, 11),
            optimal: 12.31370850,
        }];
        let again = parse_scen("s", &scen_to_text(&p)).unwrap();
        assert_eq!(again, p);
    }
}
