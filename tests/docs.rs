//! The docs' shape, held: the guide's contents list is its headings, its prose comes in
//! paragraphs a reader can take in, and its sections stay short enough to find things in.

use rata_tests::repo;

/// Most lines a prose paragraph of the guide may have.
const MAX_PARAGRAPH: usize = 8;
/// Most lines between two headings of the guide (code blocks and tables included; "about
/// 60": a long example output may take a few more).
const MAX_SECTION: usize = 64;

/// What a line of Markdown is, for these checks.
#[derive(PartialEq)]
enum Line<'a> {
    Heading(&'a str),
    /// Blank, a table row, an image, a list item or its continuation: not prose.
    Break,
    Prose,
}

/// The lines of `text` outside code blocks, each with its number and kind.
fn lines(text: &str) -> Vec<(usize, Line<'_>)> {
    let (mut code, mut in_list, mut out) = (false, false, Vec::new());
    for (i, l) in text.lines().enumerate() {
        if l.starts_with("```") {
            code = !code;
            in_list = false;
            out.push((i + 1, Line::Break));
            continue;
        }
        if code {
            continue;
        }
        let t = l.trim_start();
        let item = t.starts_with("- ")
            || t.starts_with("* ")
            || t.split_once(". ")
                .is_some_and(|(n, _)| n.parse::<u32>().is_ok());
        in_list = item || (in_list && l.starts_with("  "));
        let heading = l.strip_prefix("## ").or_else(|| l.strip_prefix("### "));
        let kind = if let Some(h) = heading {
            Line::Heading(h)
        } else if t.is_empty() || t.starts_with('|') || t.starts_with("![") || in_list {
            Line::Break
        } else {
            Line::Prose
        };
        out.push((i + 1, kind));
    }
    out
}

/// GitHub's anchor for a heading.
fn anchor(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == '-' || *c == ' ' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

fn guide() -> String {
    std::fs::read_to_string(repo().join("docs/guide.md")).expect("docs/guide.md")
}

#[test]
fn the_guides_contents_list_every_heading_in_order() {
    let text = guide();
    let listed: Vec<String> = text
        .lines()
        .skip_while(|l| *l != "Contents:")
        .take_while(|l| !l.starts_with("## "))
        .filter_map(|l| l.trim_start().strip_prefix("- ["))
        .map(|l| l.to_string())
        .collect();
    let headings: Vec<String> = lines(&text)
        .into_iter()
        .filter_map(|(_, kind)| match kind {
            Line::Heading(h) => Some(format!("{h}](#{})", anchor(h))),
            _ => None,
        })
        .collect();
    assert!(headings.len() > 20, "the guide has its sections");
    assert_eq!(listed, headings, "the contents and the headings differ");
}

#[test]
fn the_guides_paragraphs_and_sections_are_short() {
    let text = guide();
    let lines = lines(&text);
    let (mut run, mut long) = (0, Vec::new());
    for (n, kind) in &lines {
        run = if *kind == Line::Prose { run + 1 } else { 0 };
        if run == MAX_PARAGRAPH + 1 {
            long.push(format!(
                "a paragraph over {MAX_PARAGRAPH} lines at line {n}"
            ));
        }
    }
    let heads: Vec<usize> = lines
        .iter()
        .filter(|(_, k)| matches!(k, Line::Heading(..)))
        .map(|(n, _)| *n)
        .chain([text.lines().count() + 1])
        .collect();
    for w in heads.windows(2) {
        if w[1] - w[0] > MAX_SECTION {
            long.push(format!(
                "the section at line {} has {} lines",
                w[0],
                w[1] - w[0]
            ));
        }
    }
    assert!(long.is_empty(), "docs/guide.md: {long:#?}");
}

#[test]
fn the_checks_see_what_they_should() {
    let text = "## A `b`: c\n\nOne\ntwo\n\n```\nnot\nprose\n```\n- item\n  more\n| t |\n";
    let kinds: Vec<bool> = lines(text).iter().map(|(_, k)| *k == Line::Prose).collect();
    assert_eq!(
        kinds,
        [
            false, false, true, true, false, false, false, false, false, false
        ]
    );
    assert_eq!(anchor("A `b`: c"), "a-b-c");
    assert_eq!(anchor("Shards: `--shard K/N`"), "shards---shard-kn");
}

/// The repository paths a document names (`shared/...`, `scripts/...` and the like), each
/// with its line.
fn named_paths(text: &str) -> Vec<(usize, String)> {
    const ROOTS: [&str; 7] = [
        "shared/",
        "tests/",
        "scripts/",
        "auctioneer/",
        "agent/",
        "scenarios/",
        "fuzz/",
    ];
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        for root in ROOTS {
            for (at, _) in line.match_indices(root) {
                // A path starts the word: not `docs/shared/` or `a/tests/`.
                let before = line[..at].chars().next_back();
                if before.is_some_and(|c| c.is_alphanumeric() || c == '/' || c == '.') {
                    continue;
                }
                let path: String = line[at..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || "_./-".contains(*c))
                    .collect();
                let path = path.trim_end_matches(['.', '/']).to_string();
                // Placeholders (`swarm-<N>x5x3.toml`) and globs are not paths.
                let exact = !line[at + path.len()..].starts_with(['<', '*', '{']);
                if exact && path.len() > root.len() {
                    out.push((n + 1, path));
                }
            }
        }
    }
    out
}

#[test]
fn every_path_the_docs_name_exists() {
    let repo = repo();
    let mut docs = vec![
        repo.join("README.md"),
        repo.join("shared/examples/README.md"),
    ];
    for dir in ["docs", "docs/design"] {
        let mut md: Vec<_> = std::fs::read_dir(repo.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "md"))
            .collect();
        md.sort();
        docs.extend(md);
    }
    let mut missing = Vec::new();
    for doc in &docs {
        let text = std::fs::read_to_string(doc).unwrap();
        for (n, path) in named_paths(&text) {
            if !repo.join(&path).exists() {
                let doc = doc.strip_prefix(&repo).unwrap().display();
                missing.push(format!("{doc}:{n}: {path}"));
            }
        }
    }
    assert!(missing.is_empty(), "named but not there: {missing:#?}");
}

#[test]
fn the_path_scan_sees_what_it_should() {
    let text =
        "see `shared/src/lib.rs`, scripts/soak.py. and docs/shared/x\nscenarios/swarm-<n>x5x3.toml";
    let paths: Vec<String> = named_paths(text).into_iter().map(|(_, p)| p).collect();
    assert_eq!(paths, ["shared/src/lib.rs", "scripts/soak.py"]);
}

/// A design note's text with its lines joined and runs of spaces made one, so a phrase
/// is found wherever the note wraps it.
fn note(name: &str) -> String {
    let text = std::fs::read_to_string(repo().join("docs/design").join(name)).unwrap();
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// 250000 as the notes write it: "250 000".
fn spaced(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

#[test]
fn the_constants_the_design_notes_quote_are_the_codes() {
    use rata_core::transport::ipc::{ANNOUNCEMENT_GROUP, ANNOUNCEMENT_SAMPLES, REPORT_GROUP};
    use rata_proto::lanes::MAX_LANES;
    use rata_proto::restarts::{
        FAILING_LIMIT, OPEN_GAP, OPEN_WORK_BUDGET, REPAIR_FAILING_LIMIT, REPAIR_PATIENCE,
        ROBOT_ROUNDS, ROUND_BUDGET, WORK_BUDGET,
    };
    use rata_solvers::{bound::BRANCH_GAP, certificate::BOXES};
    let rounds = format!("max({ROUND_BUDGET}, {ROBOT_ROUNDS:e} / robots)");
    let quotes: Vec<(&str, String)> = vec![
        (
            "restarts.md",
            format!("{} boxes (`certificate::BOXES`)", spaced(BOXES)),
        ),
        (
            "restarts.md",
            format!("more than {OPEN_GAP:e} below it (`OPEN_GAP`)"),
        ),
        (
            "restarts.md",
            format!("{}x (`OPEN_WORK_BUDGET`)", OPEN_WORK_BUDGET / WORK_BUDGET),
        ),
        (
            "restarts.md",
            format!("After {FAILING_LIMIT} kicks per lane without a gain"),
        ),
        ("restarts.md", rounds.clone()),
        ("lanes.md", format!("Up to {MAX_LANES} local searches")),
        ("lanes.md", rounds.clone()),
        ("auction.md", rounds),
        (
            "missions.md",
            format!(
                "{REPAIR_PATIENCE} rounds after the last gain where the best is within {OPEN_GAP:e} of the ceiling (`REPAIR_PATIENCE`)"
            ),
        ),
        (
            "missions.md",
            format!(
                "after {REPAIR_FAILING_LIMIT} kicks per lane in a row without a gain (`REPAIR_FAILING_LIMIT`)"
            ),
        ),
        ("references.md", format!("+ {BRANCH_GAP:e} (`BRANCH_GAP`")),
        (
            "swarm.md",
            format!(
                "per group of {ANNOUNCEMENT_GROUP} robots, each publisher preallocating {ANNOUNCEMENT_SAMPLES} samples"
            ),
        ),
        (
            "swarm.md",
            format!("reports come in per group of {REPORT_GROUP}"),
        ),
    ];
    // Each note read once, whatever it is asked for.
    let mut notes = std::collections::HashMap::new();
    let wrong: Vec<String> = quotes
        .iter()
        .filter(|(name, phrase)| {
            let text = notes.entry(*name).or_insert_with(|| note(name));
            !text.contains(phrase.as_str())
        })
        .map(|(name, phrase)| format!("{name}: {phrase:?}"))
        .collect();
    assert!(wrong.is_empty(), "the notes do not say: {wrong:#?}");
}

#[test]
fn spaced_numbers_read_as_the_notes_write_them() {
    assert_eq!(spaced(250_000), "250 000");
    assert_eq!(spaced(1_000_000), "1 000 000");
    assert_eq!(spaced(700), "700");
    assert_eq!(format!("{:e}", 7e5), "7e5");
}
