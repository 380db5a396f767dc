//! The models the tests and the examples run by name, and what is known of each: the one list,
//! `models/catalogue.txt` (its header says what each column means).

/// One line of `models/catalogue.txt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The file in `models/`.
    pub file: &'static str,
    /// Its connected parts.
    pub parts: usize,
    /// Closed and manifold as given.
    pub watertight: bool,
    /// Handles, summed over the parts (the cow's pinched vertex is no handle).
    pub genus: usize,
    /// The bridged gaps of the cage the release before issue 34 made at the defaults
    /// (`metrics.bridged_gaps`, rounded up to 3 decimals); `None` (`-`) for a model without
    /// gap points. No cage may bridge more.
    pub bridged: Option<f64>,
    /// Tagged `catalogue`: checked by `tests/catalogue.rs`, one test each.
    pub catalogue: bool,
    /// Tagged `examples`: in the examples' list.
    pub examples: bool,
}

/// The text of `models/catalogue.txt`.
pub const TEXT: &str = include_str!("../../../models/catalogue.txt");

/// Every model of `models/catalogue.txt`, in its order. Panics, naming the line, on a line it
/// cannot read.
pub fn all() -> Vec<Model> {
    parse(TEXT).unwrap_or_else(|e| panic!("models/catalogue.txt: {e}"))
}

/// The models tagged `catalogue`, in the file's order.
pub fn catalogue() -> Vec<Model> {
    all().into_iter().filter(|m| m.catalogue).collect()
}

/// The files of the models tagged `examples`, in the file's order: what the examples run.
pub fn examples() -> Vec<&'static str> {
    all()
        .into_iter()
        .filter(|m| m.examples)
        .map(|m| m.file)
        .collect()
}

/// The model of `file`, if the list has it.
pub fn find(file: &str) -> Option<Model> {
    all().into_iter().find(|m| m.file == file)
}

/// The models of `text` (the format of `models/catalogue.txt`: `#` starts a comment line; each
/// other non-blank line is `file parts watertight genus bridged tag...`, watertight `yes` or
/// `no`, bridged a number or `-`, the tags `catalogue` and `examples`), or the first line it
/// cannot read and why.
pub fn parse(text: &'static str) -> Result<Vec<Model>, String> {
    let mut models = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let model = parse_line(line).map_err(|e| format!("line {}: {e}: {line}", k + 1))?;
        models.push(model);
    }
    Ok(models)
}

fn parse_line(line: &'static str) -> Result<Model, String> {
    let mut words = line.split_whitespace();
    let mut next = |what: &str| words.next().ok_or(format!("no {what}"));
    let file = next("file")?;
    let parts = next("parts")?;
    let parts = parts.parse().map_err(|_| format!("parts {parts}"))?;
    let watertight = match next("watertight")? {
        "yes" => true,
        "no" => false,
        other => return Err(format!("watertight {other} (yes or no)")),
    };
    let genus = next("genus")?;
    let genus = genus.parse().map_err(|_| format!("genus {genus}"))?;
    let bridged = match next("bridged")? {
        "-" => None,
        b => Some(b.parse().map_err(|_| format!("bridged {b}"))?),
    };
    let mut model = Model {
        file,
        parts,
        watertight,
        genus,
        bridged,
        catalogue: false,
        examples: false,
    };
    for tag in words {
        let flag = match tag {
            "catalogue" => &mut model.catalogue,
            "examples" => &mut model.examples,
            other => return Err(format!("unknown tag {other}")),
        };
        if std::mem::replace(flag, true) {
            return Err(format!("tag {tag} twice"));
        }
    }
    Ok(model)
}
