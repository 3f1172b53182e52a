//! Display equations as a textbook sets them, drawn with egui's own text: a small TeX subset
//! (what the notebook's equations use) laid out into boxes with sub- and superscripts, stacked
//! limits on Σ, fractions and hats. No renderer, no images: it costs the page a few KiB of
//! code and looks the same natively and in the browser.
//!
//! The subset: letters, digits, `+ - = ( ) [ ] , . | '`; `_x`, `_{…}`, `^x`, `^{…}`; `\sum` with
//! limits; `\frac{…}{…}`; `\hat{X}` (and `\hat X`); `\mathrm{…}`; Greek letters by name;
//! `\cdot`, `\approx`, `\le`, `\ge`, `\ne`, `\infty`, `\ldots`; `\,` `\;` `\quad` for space.
//! In Markdown a display equation is a paragraph of its own between `$$` marks, an inline one
//! sits between single `$` marks inside a paragraph ([`markdown`]).

use egui::{Align2, Color32, FontId, Pos2, Sense, Ui, Vec2};

/// One parsed piece of an equation.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Text(String),
    Row(Vec<Node>),
    Scripts {
        base: Box<Node>,
        sub: Option<Box<Node>>,
        sup: Option<Box<Node>>,
    },
    /// Σ with its limits below and above.
    Sum {
        sub: Option<Box<Node>>,
        sup: Option<Box<Node>>,
    },
    Frac(Box<Node>, Box<Node>),
    Space(f32),
}

fn symbol(name: &str) -> Option<&'static str> {
    Some(match name {
        "alpha" => "α",
        "beta" => "β",
        "gamma" => "γ",
        "delta" => "δ",
        "epsilon" | "varepsilon" => "ε",
        "lambda" => "λ",
        "mu" => "μ",
        "pi" => "π",
        "rho" => "ρ",
        "sigma" => "σ",
        "tau" => "τ",
        "theta" => "θ",
        "Delta" => "Δ",
        "Sigma" => "Σ",
        "cdot" => "·",
        "approx" => "≈",
        "le" => "≤",
        "ge" => "≥",
        "ne" => "≠",
        "infty" => "∞",
        "ldots" => "…",
        _ => return None,
    })
}

/// The accented form of one letter (`\hat{A}` → Â), or the letter with a combining hat.
fn hat(s: &str) -> String {
    match s {
        "A" => "Â".into(),
        "a" => "â".into(),
        other => format!("{other}\u{302}"),
    }
}

struct Parser<'a> {
    chars: std::iter::Peekable<std::str::Chars<'a>>,
}

impl Parser<'_> {
    fn parse(tex: &str) -> Result<Node, String> {
        let mut p = Parser {
            chars: tex.chars().peekable(),
        };
        let row = p.row(false)?;
        match p.chars.next() {
            None => Ok(row),
            Some(c) => Err(format!("unexpected `{c}`")),
        }
    }

    /// Items until the end, or until `}` when `in_group` (the `}` is left for the caller).
    fn row(&mut self, in_group: bool) -> Result<Node, String> {
        let mut items = vec![];
        while let Some(&c) = self.chars.peek() {
            match c {
                '}' if in_group => break,
                '}' => return Err("a `}` without its `{`".into()),
                '_' | '^' => {
                    self.chars.next();
                    let arg = self.argument()?;
                    let last = items.pop().unwrap_or(Node::Text(String::new()));
                    items.push(attach(last, c, arg));
                }
                _ => {
                    if let Some(n) = self.atom()? {
                        items.push(n);
                    }
                }
            }
        }
        Ok(Node::Row(items))
    }

    /// One item: a `{…}` group, a command, or a character.
    fn atom(&mut self) -> Result<Option<Node>, String> {
        let Some(c) = self.chars.next() else {
            return Err("an equation ends where something was expected".into());
        };
        Ok(Some(match c {
            '{' => {
                let r = self.row(true)?;
                if self.chars.next() != Some('}') {
                    return Err("a `{` without its `}`".into());
                }
                r
            }
            '\\' => return self.command(),
            ' ' | '\n' | '\t' => return Ok(None),
            '-' => Node::Text("−".into()),
            '*' => Node::Text("·".into()),
            c => Node::Text(c.to_string()),
        }))
    }

    fn argument(&mut self) -> Result<Node, String> {
        loop {
            if let Some(n) = self.atom()? {
                return Ok(n);
            }
        }
    }

    fn command(&mut self) -> Result<Option<Node>, String> {
        let mut name = String::new();
        while let Some(&c) = self.chars.peek() {
            if c.is_ascii_alphabetic() {
                name.push(c);
                self.chars.next();
            } else {
                break;
            }
        }
        if name.is_empty() {
            // `\,` `\;` `\ ` and escaped characters.
            return Ok(Some(match self.chars.next() {
                Some(',') => Node::Space(0.17),
                Some(';') => Node::Space(0.28),
                Some(' ') => Node::Space(0.25),
                Some(c) => Node::Text(c.to_string()),
                None => return Err("a `\\` at the end".into()),
            }));
        }
        Ok(Some(match name.as_str() {
            "sum" => Node::Sum {
                sub: None,
                sup: None,
            },
            "frac" => {
                let num = self.argument()?;
                let den = self.argument()?;
                Node::Frac(Box::new(num), Box::new(den))
            }
            "hat" => match self.argument()? {
                Node::Text(t) => Node::Text(hat(&t)),
                Node::Row(r) if r.len() == 1 && matches!(r[0], Node::Text(_)) => match &r[0] {
                    Node::Text(t) => Node::Text(hat(t)),
                    _ => unreachable!(),
                },
                other => other,
            },
            "mathrm" | "operatorname" | "text" => self.argument()?,
            "quad" => Node::Space(1.0),
            "left" | "right" => return Ok(None),
            other => Node::Text(
                symbol(other)
                    .ok_or_else(|| format!("unknown command `\\{other}`"))?
                    .into(),
            ),
        }))
    }
}

fn attach(base: Node, which: char, arg: Node) -> Node {
    let arg = Some(Box::new(arg));
    match base {
        Node::Sum { sub, sup } => match which {
            '_' => Node::Sum { sub: arg, sup },
            _ => Node::Sum { sub, sup: arg },
        },
        Node::Scripts { base, sub, sup } => match which {
            '_' => Node::Scripts {
                base,
                sub: arg,
                sup,
            },
            _ => Node::Scripts {
                base,
                sub,
                sup: arg,
            },
        },
        base => match which {
            '_' => Node::Scripts {
                base: Box::new(base),
                sub: arg,
                sup: None,
            },
            _ => Node::Scripts {
                base: Box::new(base),
                sub: None,
                sup: arg,
            },
        },
    }
}

/// A laid-out box: its size above and below the baseline, and what to draw, relative to the
/// box's left end on the baseline.
#[derive(Default)]
struct Laid {
    width: f32,
    ascent: f32,
    descent: f32,
    texts: Vec<(Pos2, String, f32)>,
    lines: Vec<(Pos2, Pos2)>,
}

impl Laid {
    fn place(&mut self, other: Laid, at: Vec2) {
        self.texts
            .extend(other.texts.into_iter().map(|(p, t, s)| (p + at, t, s)));
        self.lines
            .extend(other.lines.into_iter().map(|(a, b)| (a + at, b + at)));
    }
}

/// Text metrics of the proportional font at `size` (ascent above the baseline, descent below).
fn text_box(ui: &Ui, text: &str, size: f32) -> Laid {
    let galley = ui.ctx().fonts_mut(|f| {
        f.layout_no_wrap(text.to_string(), FontId::proportional(size), Color32::WHITE)
    });
    let w = galley.size().x;
    Laid {
        width: w,
        ascent: 0.78 * size,
        descent: 0.24 * size,
        texts: vec![(Pos2::new(0.0, 0.0), text.to_string(), size)],
        lines: vec![],
    }
}

fn layout(ui: &Ui, n: &Node, size: f32, body: f32) -> Laid {
    match n {
        Node::Text(t) => text_box(ui, t, size),
        Node::Space(em) => Laid {
            width: em * size,
            ..Default::default()
        },
        Node::Row(items) => {
            let mut out = Laid::default();
            for (i, it) in items.iter().enumerate() {
                // Thin spaces around relations and binary operators, as TeX sets them.
                let pad = match it {
                    Node::Text(t) if ["=", "≈", "≤", "≥", "≠"].contains(&t.as_str()) => {
                        0.28
                    }
                    Node::Text(t) if ["+", "−", "·"].contains(&t.as_str()) && i > 0 => 0.22,
                    _ => 0.0,
                } * size
                    // Scripts (smaller than the equation's own size) set them tight.
                    * if size < 0.9 * body { 0.3 } else { 1.0 };
                let l = layout(ui, it, size, body);
                out.ascent = out.ascent.max(l.ascent);
                out.descent = out.descent.max(l.descent);
                let x = out.width + pad;
                out.width = x + l.width + pad;
                out.place(l, Vec2::new(x, 0.0));
            }
            out
        }
        Node::Scripts { base, sub, sup } => {
            let mut out = layout(ui, base, size, body);
            let small = size * 0.68;
            let x = out.width + 0.04 * size;
            let mut w: f32 = 0.0;
            if let Some(s) = sup {
                let l = layout(ui, s, small, body);
                let up = 0.42 * size;
                out.ascent = out.ascent.max(up + l.ascent);
                w = w.max(l.width);
                out.place(l, Vec2::new(x, -up));
            }
            if let Some(s) = sub {
                let l = layout(ui, s, small, body);
                let down = 0.26 * size;
                out.descent = out.descent.max(down + l.descent);
                w = w.max(l.width);
                out.place(l, Vec2::new(x, down));
            }
            out.width = x + w + 0.04 * size;
            out
        }
        Node::Sum { sub, sup } => {
            let sigma = text_box(ui, "Σ", size * 1.75);
            let small = size * 0.62;
            let lsub = sub.as_ref().map(|s| layout(ui, s, small, body));
            let lsup = sup.as_ref().map(|s| layout(ui, s, small, body));
            let w = [
                Some(sigma.width),
                lsub.as_ref().map(|l| l.width),
                lsup.as_ref().map(|l| l.width),
            ]
            .into_iter()
            .flatten()
            .fold(0.0, f32::max);
            // Σ centred on the maths axis, slightly above the baseline.
            let lift = 0.12 * size;
            let mut out = Laid {
                width: w + 0.15 * size,
                ascent: sigma.ascent + lift,
                descent: (sigma.descent - lift).max(0.0),
                ..Default::default()
            };
            out.place(sigma.centred(w), Vec2::new(0.0, -lift));
            if let Some(l) = lsup {
                let y = -(out.ascent + l.descent + 0.04 * size);
                out.ascent = -y + l.ascent;
                out.place(l.centred(w), Vec2::new(0.0, y));
            }
            if let Some(l) = lsub {
                let y = out.descent + l.ascent + 0.06 * size;
                out.descent = y + l.descent;
                out.place(l.centred(w), Vec2::new(0.0, y));
            }
            out
        }
        Node::Frac(num, den) => {
            let small = size * 0.85;
            let (a, b) = (layout(ui, num, small, body), layout(ui, den, small, body));
            let w = a.width.max(b.width) + 0.2 * size;
            let axis = -0.28 * size;
            let gap = 0.12 * size;
            let mut out = Laid {
                width: w,
                ascent: -axis + gap + a.descent + a.ascent,
                descent: axis + gap + b.ascent + b.descent,
                ..Default::default()
            };
            out.lines.push((Pos2::new(0.0, axis), Pos2::new(w, axis)));
            let (up, down) = (axis - gap - a.descent, axis + gap + b.ascent);
            out.place(a.centred(w), Vec2::new(0.0, up));
            out.place(b.centred(w), Vec2::new(0.0, down));
            out
        }
    }
}

impl Laid {
    /// This box moved right to be centred in `width`.
    fn centred(mut self, width: f32) -> Laid {
        let dx = (width - self.width) / 2.0;
        for t in &mut self.texts {
            t.0.x += dx;
        }
        for l in &mut self.lines {
            l.0.x += dx;
            l.1.x += dx;
        }
        self.width = width;
        self
    }
}

/// Paints `laid` with its baseline's left end at `origin`.
fn paint(ui: &Ui, laid: &Laid, origin: Pos2, clip: egui::Rect) {
    let color = ui.visuals().strong_text_color();
    let painter = ui.painter_at(clip.expand(2.0));
    for (p, text, s) in &laid.texts {
        // Texts are placed by their baseline: egui draws from the top of the row.
        painter.text(
            origin + p.to_vec2() + Vec2::new(0.0, -0.78 * s),
            Align2::LEFT_TOP,
            text,
            FontId::proportional(*s),
            color,
        );
    }
    for (a, b) in &laid.lines {
        painter.line_segment(
            [origin + a.to_vec2(), origin + b.to_vec2()],
            egui::Stroke::new(1.0, color),
        );
    }
}

/// Draws the equation `tex` centred on its own line, at 1.25 × the body text's size; an
/// equation the subset cannot read is shown as its source, in the error colour, with why.
pub fn equation(ui: &mut Ui, tex: &str) -> egui::Response {
    let size = 1.25 * egui::TextStyle::Body.resolve(ui.style()).size;
    let node = match Parser::parse(tex) {
        Ok(n) => n,
        Err(e) => {
            return ui.colored_label(ui.visuals().error_fg_color, format!("{tex}  ({e})"));
        }
    };
    let laid = layout(ui, &node, size, size);
    let height = laid.ascent + laid.descent + 0.3 * size;
    let (rect, response) =
        ui.allocate_exact_size(Vec2::new(ui.available_width(), height), Sense::hover());
    let origin = Pos2::new(
        rect.center().x - laid.width / 2.0,
        rect.top() + 0.15 * size + laid.ascent,
    );
    paint(ui, &laid, origin, rect);
    response.on_hover_text(tex)
}

/// Draws `tex` inside a line of text, at the body text's size, as one unbreakable box (an
/// equation the subset cannot read: its source, in the error colour).
pub fn inline(ui: &mut Ui, tex: &str) -> egui::Response {
    let size = egui::TextStyle::Body.resolve(ui.style()).size;
    let node = match Parser::parse(tex) {
        Ok(n) => n,
        Err(e) => {
            return ui.colored_label(ui.visuals().error_fg_color, format!("{tex} ({e})"));
        }
    };
    let laid = layout(ui, &node, size, size);
    // At least a text row's height, so a line's plain words and its formulas share a baseline.
    let row = ui.text_style_height(&egui::TextStyle::Body);
    let (ascent, descent) = (laid.ascent.max(0.78 * row), laid.descent.max(0.22 * row));
    let (rect, response) =
        ui.allocate_exact_size(Vec2::new(laid.width, ascent + descent), Sense::hover());
    paint(ui, &laid, Pos2::new(rect.left(), rect.top() + ascent), rect);
    response.on_hover_text(tex)
}

/// A paragraph's pieces: plain text, `**bold**`, `*italic*`, `` `code` `` and `$math$`.
#[derive(Debug, PartialEq)]
enum Piece<'a> {
    Plain(&'a str),
    Bold(&'a str),
    Italic(&'a str),
    Code(&'a str),
    Math(&'a str),
}

/// Splits a paragraph into [`Piece`]s; an opening mark without its closing one is plain text.
fn pieces<'a>(text: &'a str) -> Vec<Piece<'a>> {
    let mut out = vec![];
    let mut rest = text;
    let mut plain_from = 0usize;
    let mut at = 0usize;
    let base = text;
    while let Some(off) = rest.find(['*', '`', '$']) {
        let i = at + off;
        let (mark, make): (&str, fn(&'a str) -> Piece<'a>) = if base[i..].starts_with("**") {
            ("**", Piece::Bold)
        } else if base[i..].starts_with('*') {
            ("*", Piece::Italic)
        } else if base[i..].starts_with('`') {
            ("`", Piece::Code)
        } else {
            ("$", Piece::Math)
        };
        let open = i + mark.len();
        match base[open..].find(mark) {
            Some(len) if len > 0 => {
                if plain_from < i {
                    out.push(Piece::Plain(&base[plain_from..i]));
                }
                out.push(make(&base[open..open + len]));
                at = open + len + mark.len();
                plain_from = at;
            }
            _ => at = open,
        }
        rest = &base[at..];
    }
    if plain_from < base.len() {
        out.push(Piece::Plain(&base[plain_from..]));
    }
    out
}

/// A paragraph with inline equations, its words flowing around them as egui's labels do.
fn inline_paragraph(ui: &mut Ui, text: &str) {
    ui.horizontal_wrapped(|ui| {
        ui.spacing_mut().item_spacing.x = 0.0;
        for p in pieces(text) {
            match p {
                Piece::Plain(t) => {
                    ui.label(t);
                }
                Piece::Bold(t) => {
                    ui.label(egui::RichText::new(t).strong());
                }
                Piece::Italic(t) => {
                    ui.label(egui::RichText::new(t).italics());
                }
                Piece::Code(t) => {
                    ui.code(t);
                }
                Piece::Math(t) => {
                    inline(ui, t.trim());
                }
            }
        }
    });
    ui.add_space(0.4 * ui.text_style_height(&egui::TextStyle::Body));
}

/// Markdown with equations: paragraphs between `$$` marks are typeset by [`equation`];
/// a paragraph with `$…$` in it is laid out here, its formulas by [`inline`] (bold, italics
/// and code spans kept); the rest goes to CommonMark.
pub fn markdown(ui: &mut Ui, md: &mut egui_commonmark::CommonMarkCache, text: &str) {
    for (i, part) in text.split("$$").enumerate() {
        if i % 2 == 1 {
            equation(ui, part.trim());
            continue;
        }
        let mut prose = String::new();
        let flush = |ui: &mut Ui, md: &mut egui_commonmark::CommonMarkCache, prose: &mut String| {
            if !prose.trim().is_empty() {
                egui_commonmark::CommonMarkViewer::new().show(ui, md, prose.trim());
            }
            prose.clear();
        };
        for para in part.split("\n\n") {
            if pieces(para).iter().any(|p| matches!(p, Piece::Math(_))) {
                flush(ui, md, &mut prose);
                inline_paragraph(ui, para.trim());
            } else {
                prose.push_str(para);
                prose.push_str("\n\n");
            }
        }
        flush(ui, md, &mut prose);
    }
}

/// Every formula in a notebook text (display and inline), for tests of the texts.
pub fn formulas(text: &str) -> Vec<&str> {
    let mut out = vec![];
    for (i, part) in text.split("$$").enumerate() {
        if i % 2 == 1 {
            out.push(part.trim());
        } else {
            for para in part.split("\n\n") {
                for p in pieces(para) {
                    if let Piece::Math(t) = p {
                        out.push(t.trim());
                    }
                }
            }
        }
    }
    out
}

/// Whether `tex` is in the subset (for tests of the notebook's texts).
pub fn parses(tex: &str) -> Result<(), String> {
    Parser::parse(tex).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_subset_parses_the_notebooks_equations_and_refuses_the_rest() {
        for tex in [
            r"\hat{A}_t^T = \sum_{l=0}^{T-t} (\gamma\lambda)^l \delta_{t+l}",
            r"\delta_t = r_t + \gamma V(s_{t+1}) - V(s_t)",
            r"B_t = \hat{A}_t^D - \hat{A}_t^T = (\gamma\lambda)^{T-t} \cdot B_T",
            r"\mathrm{Var}(\hat{A}_t) \approx \frac{1 - (\gamma\lambda)^{2(T-t)}}{1 - (\gamma\lambda)^2} \sigma^2",
        ] {
            assert_eq!(parses(tex), Ok(()), "{tex}");
        }
        assert!(
            parses(r"\nosuch{x}")
                .unwrap_err()
                .contains("unknown command")
        );
        assert!(parses("a_{b").unwrap_err().contains("without its `}`"));
        assert!(parses("a}").is_err());
        assert!(parses(r"x^").is_err());
        // Scripts attach to what precedes them; a second one of the same kind replaces.
        let n = Parser::parse("x_1^2").unwrap();
        assert!(matches!(
            &n,
            Node::Row(r) if matches!(&r[0], Node::Scripts { sub: Some(_), sup: Some(_), .. })
        ));
        assert_eq!(
            Parser::parse(r"\hat{A}").unwrap(),
            Node::Row(vec![Node::Text("Â".into())])
        );
    }

    #[test]
    fn a_paragraph_splits_into_text_emphasis_code_and_formulas() {
        use Piece::*;
        assert_eq!(
            pieces(r"With **zero** the gap $B_T$ holds `γ V` and *more*: $\delta_T = r_T$."),
            vec![
                Plain("With "),
                Bold("zero"),
                Plain(" the gap "),
                Math("B_T"),
                Plain(" holds "),
                Code("γ V"),
                Plain(" and "),
                Italic("more"),
                Plain(": "),
                Math(r"\delta_T = r_T"),
                Plain("."),
            ]
        );
        // A mark without its pair is text.
        assert_eq!(pieces("costs $5 a run"), vec![Plain("costs $5 a run")]);
        assert_eq!(pieces("a * b"), vec![Plain("a * b")]);
        assert_eq!(
            formulas("x $a_1$ y\n\n$$b^2$$\n\nz $c$"),
            vec!["a_1", "b^2", "c"]
        );
    }
}
