//! HyFyDy / SCONE model files (`.hfd`): a property tree of `key = value`, `key { ... }` and
//! `key [ { ... } ... ]`. We read the muscles (`point_path_muscle { name max_isometric_force
//! optimal_fiber_length tendon_slack_length pennation_angle ... }`).

use std::path::{Path, PathBuf};

/// A node of the property tree.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Node {
    pub key: String,
    pub value: Option<String>,
    pub children: Vec<Node>,
    pub line: usize,
}

impl Node {
    pub fn get(&self, key: &str) -> Option<&str> {
        self.children
            .iter()
            .find(|c| c.key == key)
            .and_then(|c| c.value.as_deref())
    }
}

/// A muscle of an .hfd model (SI units, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct HfdMuscle {
    pub name: String,
    pub max_isometric_force: f64,
    pub optimal_fiber_length: f64,
    pub tendon_slack_length: f64,
    pub pennation_angle: f64,
    pub line: usize,
}

/// Errors reading an .hfd file, with the line.
#[derive(Debug, thiserror::Error)]
pub enum HfdError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Eq,
    Open(char),
    Close(char),
}

fn tokenize(text: &str, path: &Path) -> Result<Vec<(Tok, usize)>, HfdError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("");
        let mut chars = line.char_indices().peekable();
        while let Some(&(start, c)) = chars.peek() {
            match c {
                c if c.is_whitespace() => {
                    chars.next();
                }
                '=' => {
                    chars.next();
                    out.push((Tok::Eq, i + 1));
                }
                '{' | '[' => {
                    chars.next();
                    out.push((Tok::Open(c), i + 1));
                }
                '}' | ']' => {
                    chars.next();
                    out.push((Tok::Close(c), i + 1));
                }
                '"' => {
                    chars.next();
                    let rest = &line[start + 1..];
                    let Some(end) = rest.find('"') else {
                        return Err(HfdError::Syntax {
                            path: path.into(),
                            line: i + 1,
                            message: "unclosed quote".into(),
                        });
                    };
                    out.push((Tok::Word(rest[..end].to_owned()), i + 1));
                    for _ in 0..=end {
                        chars.next();
                    }
                }
                _ => {
                    let mut end = line.len();
                    while let Some(&(j, d)) = chars.peek() {
                        if d.is_whitespace() || "={}[]".contains(d) {
                            end = j;
                            break;
                        }
                        chars.next();
                    }
                    out.push((Tok::Word(line[start..end].to_owned()), i + 1));
                }
            }
        }
    }
    Ok(out)
}

fn parse_items(
    toks: &[(Tok, usize)],
    pos: &mut usize,
    close: Option<char>,
    path: &Path,
) -> Result<Vec<Node>, HfdError> {
    let err = |line: usize, message: String| HfdError::Syntax {
        path: path.into(),
        line,
        message,
    };
    let mut items = Vec::new();
    while *pos < toks.len() {
        let (tok, line) = toks[*pos].clone();
        match tok {
            Tok::Close(c) => {
                return if Some(if c == '}' { '{' } else { '[' }) == close {
                    *pos += 1;
                    Ok(items)
                } else {
                    Err(err(line, format!("unexpected `{c}`")))
                };
            }
            Tok::Open(c) if close == Some('[') => {
                // An anonymous element of an array.
                *pos += 1;
                let children = parse_items(toks, pos, Some(c), path)?;
                items.push(Node {
                    key: String::new(),
                    value: None,
                    children,
                    line,
                });
            }
            Tok::Word(key) => {
                *pos += 1;
                match toks.get(*pos) {
                    Some((Tok::Eq, _)) => {
                        *pos += 1;
                        match toks.get(*pos) {
                            Some((Tok::Word(v), _)) => {
                                *pos += 1;
                                items.push(Node {
                                    key,
                                    value: Some(v.clone()),
                                    children: vec![],
                                    line,
                                });
                            }
                            _ => return Err(err(line, format!("`{key} =` has no value"))),
                        }
                    }
                    Some((Tok::Open(c), _)) => {
                        let c = *c;
                        *pos += 1;
                        let children = parse_items(toks, pos, Some(c), path)?;
                        items.push(Node {
                            key,
                            value: None,
                            children,
                            line,
                        });
                    }
                    _ => {
                        return Err(err(
                            line,
                            format!("`{key}` is followed by neither `=` nor a block"),
                        ));
                    }
                }
            }
            other => return Err(err(line, format!("unexpected {other:?}"))),
        }
    }
    match close {
        None => Ok(items),
        Some(c) => Err(err(
            toks.last().map_or(1, |t| t.1),
            format!("file ends before the `{c}` block closes"),
        )),
    }
}

/// Parses an .hfd file into its top-level nodes.
pub fn parse(text: &str, path: &Path) -> Result<Vec<Node>, HfdError> {
    let toks = tokenize(text, path)?;
    let mut pos = 0;
    parse_items(&toks, &mut pos, None, path)
}

fn collect<'a>(nodes: &'a [Node], out: &mut Vec<&'a Node>) {
    for n in nodes {
        if n.key.ends_with("muscle") && n.get("name").is_some() {
            out.push(n);
        }
        collect(&n.children, out);
    }
}

/// Reads the muscles of an .hfd model.
pub fn read_muscles(path: impl AsRef<Path>) -> Result<Vec<HfdMuscle>, HfdError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| HfdError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let nodes = parse(&text, path)?;
    let mut found = Vec::new();
    collect(&nodes, &mut found);
    found
        .into_iter()
        .map(|n| {
            let num = |key: &str| -> Result<f64, HfdError> {
                n.get(key)
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| HfdError::Syntax {
                        path: path.into(),
                        line: n.line,
                        message: format!(
                            "muscle `{}`: no numeric `{key}`",
                            n.get("name").unwrap_or("?")
                        ),
                    })
            };
            Ok(HfdMuscle {
                name: n.get("name").unwrap_or_default().to_owned(),
                max_isometric_force: num("max_isometric_force")?,
                optimal_fiber_length: num("optimal_fiber_length")?,
                tendon_slack_length: num("tendon_slack_length")?,
                pennation_angle: n
                    .get("pennation_angle")
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.0),
                line: n.line,
            })
        })
        .collect()
}
