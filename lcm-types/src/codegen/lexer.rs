//! Splits schema text into tokens, keeping `///` and `/** */` comments as docs of the next token.

use super::ast::Pos;
use super::{Error, Result};

#[derive(Debug, Clone, PartialEq)]
pub enum Tok {
    /// `[A-Za-z_][A-Za-z0-9_]*`
    Ident(String),
    /// A numeric literal as written (validated by the parser, which knows the expected type).
    Number(String),
    /// One of `{ } [ ] ; = , .`
    Punct(char),
    Eof,
}

impl Tok {
    /// How the token reads in an error message.
    pub fn describe(&self) -> String {
        match self {
            Self::Ident(s) => format!("`{s}`"),
            Self::Number(s) => format!("number `{s}`"),
            Self::Punct(c) => format!("`{c}`"),
            Self::Eof => "end of file".to_string(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub pos: Pos,
    /// Doc comments that came right before this token.
    pub docs: Vec<String>,
}

struct Cursor<'a> {
    chars: Vec<char>,
    i: usize,
    line: u32,
    col: u32,
    file: &'a str,
}

impl Cursor<'_> {
    fn peek(&self, k: usize) -> Option<char> {
        self.chars.get(self.i + k).copied()
    }
    fn pos(&self) -> Pos {
        Pos {
            line: self.line,
            col: self.col,
        }
    }
    fn bump(&mut self) -> Option<char> {
        let c = self.peek(0)?;
        self.i += 1;
        if c == '\n' {
            self.line += 1;
            self.col = 1;
        } else {
            self.col += 1;
        }
        Some(c)
    }
    fn starts_with(&self, s: &str) -> bool {
        s.chars().enumerate().all(|(k, c)| self.peek(k) == Some(c))
    }
}

fn is_ident_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Tokenizes `text`. Errors on characters outside the grammar and unterminated comments.
pub fn tokenize(file: &str, text: &str) -> Result<Vec<Token>> {
    let mut c = Cursor {
        chars: text.chars().collect(),
        i: 0,
        line: 1,
        col: 1,
        file,
    };
    let mut out = Vec::new();
    let mut docs: Vec<String> = Vec::new();
    loop {
        let Some(ch) = c.peek(0) else {
            out.push(Token {
                tok: Tok::Eof,
                pos: c.pos(),
                docs: std::mem::take(&mut docs),
            });
            return Ok(out);
        };
        let pos = c.pos();
        if ch.is_whitespace() {
            c.bump();
        } else if c.starts_with("//") {
            let doc = c.starts_with("///") && !c.starts_with("////");
            let mut line = String::new();
            while let Some(ch) = c.peek(0) {
                if ch == '\n' {
                    break;
                }
                line.push(ch);
                c.bump();
            }
            if doc {
                let line = line.trim_end_matches('\r');
                docs.push(line.strip_prefix("///").unwrap_or(line).to_string());
            }
        } else if c.starts_with("/*") {
            let doc = c.starts_with("/**") && !c.starts_with("/**/") && !c.starts_with("/***");
            c.bump();
            c.bump();
            let mut body = String::new();
            loop {
                if c.starts_with("*/") {
                    c.bump();
                    c.bump();
                    break;
                }
                match c.bump() {
                    Some(ch) => body.push(ch),
                    None => return Err(Error::at(c.file, pos, "unterminated `/*` comment")),
                }
            }
            if doc {
                docs.extend(block_doc_lines(body.strip_prefix('*').unwrap_or(&body)));
            }
        } else if is_ident_start(ch) {
            let mut s = String::new();
            while let Some(ch) = c.peek(0).filter(|&ch| is_ident_char(ch)) {
                s.push(ch);
                c.bump();
            }
            push(&mut out, &mut docs, Tok::Ident(s), pos);
        } else if ch.is_ascii_digit()
            || (ch == '-' && c.peek(1).is_some_and(|d| d.is_ascii_digit() || d == '.'))
            || (ch == '.' && c.peek(1).is_some_and(|d| d.is_ascii_digit()))
        {
            let mut s = String::new();
            s.push(ch);
            c.bump();
            while let Some(ch) = c.peek(0) {
                let hex = s.trim_start_matches('-').starts_with("0x")
                    || s.trim_start_matches('-').starts_with("0X");
                let exp_sign = (ch == '+' || ch == '-') && !hex && s.ends_with(['e', 'E']);
                if is_ident_char(ch) || ch == '.' || exp_sign {
                    s.push(ch);
                    c.bump();
                } else {
                    break;
                }
            }
            push(&mut out, &mut docs, Tok::Number(s), pos);
        } else if "{}[];=,.".contains(ch) {
            c.bump();
            push(&mut out, &mut docs, Tok::Punct(ch), pos);
        } else {
            return Err(Error::at(
                file,
                pos,
                format!("unexpected character {ch:?} (names are [A-Za-z_][A-Za-z0-9_]*)"),
            ));
        }
    }
}

fn push(out: &mut Vec<Token>, docs: &mut Vec<String>, tok: Tok, pos: Pos) {
    out.push(Token {
        tok,
        pos,
        docs: std::mem::take(docs),
    });
}

/// Lines of a `/** ... */` comment without the leading ` * ` decoration.
fn block_doc_lines(body: &str) -> Vec<String> {
    let mut lines: Vec<String> = body
        .lines()
        .map(|l| {
            let t = l.trim_start();
            match t.strip_prefix('*') {
                Some(rest) => rest.to_string(),
                None => l.to_string(),
            }
        })
        .map(|l| l.trim_end().to_string())
        .collect();
    while lines.first().is_some_and(|l| l.trim().is_empty()) {
        lines.remove(0);
    }
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(text: &str) -> Vec<Tok> {
        tokenize("t.lcm", text)
            .unwrap()
            .into_iter()
            .map(|t| t.tok)
            .collect()
    }

    #[test]
    fn splits_punctuation_and_numbers() {
        assert_eq!(
            toks("a.b x[3]={-1.5e-3,0x1F};"),
            vec![
                Tok::Ident("a".into()),
                Tok::Punct('.'),
                Tok::Ident("b".into()),
                Tok::Ident("x".into()),
                Tok::Punct('['),
                Tok::Number("3".into()),
                Tok::Punct(']'),
                Tok::Punct('='),
                Tok::Punct('{'),
                Tok::Number("-1.5e-3".into()),
                Tok::Punct(','),
                Tok::Number("0x1F".into()),
                Tok::Punct('}'),
                Tok::Punct(';'),
                Tok::Eof,
            ]
        );
    }

    #[test]
    fn hex_minus_is_not_an_exponent() {
        assert_eq!(
            toks("0x1e-3"),
            vec![
                Tok::Number("0x1e".into()),
                Tok::Number("-3".into()),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn docs_attach_to_next_token_and_plain_comments_do_not() {
        let t = tokenize(
            "t.lcm",
            "// plain\n/// one\n//// four slashes\n/** two\n  * three\n  */ x /**/ /* c */ y",
        )
        .unwrap();
        assert_eq!(t[0].tok, Tok::Ident("x".into()));
        assert_eq!(t[0].docs, vec![" one", " two", " three"]);
        assert_eq!(t[1].tok, Tok::Ident("y".into()));
        assert!(t[1].docs.is_empty());
    }

    #[test]
    fn positions_are_one_based() {
        let t = tokenize("t.lcm", "a\n  bc").unwrap();
        assert_eq!(t[1].pos, Pos { line: 2, col: 3 });
    }

    #[test]
    fn errors_carry_positions() {
        let e = tokenize("t.lcm", "int32_t a$;").unwrap_err();
        assert_eq!((e.line, e.col), (1, 10));
        assert!(e.message.contains("'$'"), "{e}");
        let e = tokenize("t.lcm", "x\n /* never closed").unwrap_err();
        assert_eq!((e.line, e.col), (2, 2));
        assert_eq!(e.to_string(), "t.lcm:2:2: error: unterminated `/*` comment");
    }
}
