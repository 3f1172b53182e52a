//! The documentation that is generated from the code is current: docs/reference.md's last
//! section holds exactly what `pgae train --help` and `pgae presets` print (regenerate it
//! with `bash scripts/gen-reference.sh`).

use crate::common::{pgae, text};

#[test]
fn reference_holds_the_current_help_and_presets() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/reference.md");
    let doc = std::fs::read_to_string(path).unwrap();
    for (args, what) in [
        (&["train", "--help"][..], "pgae train --help"),
        (&["presets"][..], "pgae presets"),
    ] {
        let o = pgae(args);
        assert!(o.status.success(), "{}", text(&o));
        let out = String::from_utf8(o.stdout).unwrap();
        let block = format!("$ {what}\n{out}```");
        assert!(
            doc.contains(&block),
            "docs/reference.md does not hold the current `{what}`: run `bash scripts/gen-reference.sh`"
        );
    }
}
