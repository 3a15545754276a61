//! Every `gelcollapse ...` command line the README and docs/**/*.md show in a shell code block
//! parses with the program's current flags, and the cheap ones run; so the documentation
//! cannot drift from the command line.
//!
//! A line is taken from a fenced block marked `sh`, `bash`, `shell` or `console`, after
//! joining `\` continuations, dropping a `$ ` prompt and a `# comment`. Placeholders are
//! handled as a reader would: `<command>` stands for every command, an optional group
//! `[--flag value]` is checked with the group in, a prose group (`[case flags]`) and an
//! elision (`...`) are left out. A line with any other `<placeholder>` is skipped and counted.

use clap::error::ErrorKind;
use clap::{CommandFactory, Parser};
use gelcollapse::cli::Cli;
use std::path::{Path, PathBuf};

use crate::common;

/// One command line of the docs: where it is, and the line as written.
#[derive(Debug, Clone)]
struct DocLine {
    file: String,
    line: usize,
    text: String,
}

/// The Markdown files checked: README.md and docs/**/*.md (the guide's pages and the
/// generated reference included).
fn doc_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md")];
    let mut docs = Vec::new();
    markdown_under(&root.join("docs"), &mut docs);
    docs.sort();
    files.extend(docs);
    files
}

/// Every `.md` file under `dir`, at any depth.
fn markdown_under(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            markdown_under(&path, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.push(path);
        }
    }
}

/// The `gelcollapse ...` lines of the shell blocks of `text`.
fn command_lines(file: &str, text: &str) -> Vec<DocLine> {
    let mut out = Vec::new();
    let mut fence: Option<bool> = None; // Some(is a shell block) inside a block
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in text.lines().enumerate() {
        let trimmed = raw.trim_start();
        if let Some(info) = trimmed.strip_prefix("```") {
            fence = match fence {
                Some(_) => None,
                None => {
                    let lang = info.split_whitespace().next().unwrap_or("");
                    Some(matches!(lang, "sh" | "bash" | "shell" | "console"))
                }
            };
            pending = None;
            continue;
        }
        if fence != Some(true) {
            continue;
        }
        let (start, mut line) = match pending.take() {
            Some((start, before)) => (start, format!("{before} {}", trimmed)),
            None => (i + 1, trimmed.to_string()),
        };
        if line.ends_with('\\') {
            line.pop();
            pending = Some((start, line.trim_end().to_string()));
            continue;
        }
        let line = line.strip_prefix("$ ").unwrap_or(&line).trim().to_string();
        if line == "gelcollapse" || line.starts_with("gelcollapse ") {
            out.push(DocLine {
                file: file.to_string(),
                line: start,
                text: line,
            });
        }
    }
    out
}

/// Shell words of `line` up to a comment or a pipe, redirection or `;`/`&&`; quotes removed.
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut in_word = false;
    let mut quote: Option<char> = None;
    for ch in line.chars() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => word.push(ch),
            None => match ch {
                '\'' | '"' => {
                    quote = Some(ch);
                    in_word = true;
                }
                '#' if !in_word => break,
                '|' | ';' | '&' | '>' if !in_word || word.is_empty() => break,
                c if c.is_whitespace() => {
                    if in_word {
                        words.push(std::mem::take(&mut word));
                        in_word = false;
                    }
                }
                c => {
                    word.push(c);
                    in_word = true;
                }
            },
        }
    }
    if in_word {
        words.push(word);
    }
    words
}

/// What a documented line becomes.
#[derive(Debug, PartialEq)]
enum Expanded {
    /// The argument vectors to parse (several for `<command>`).
    Argvs(Vec<Vec<String>>),
    /// A placeholder the test cannot fill.
    Skipped(String),
}

/// The argument vectors of a documented line, its placeholders handled (see the module doc).
fn expand(words: &[String], commands: &[String]) -> Expanded {
    let mut argv: Vec<String> = Vec::new();
    let mut group: Option<Vec<String>> = None;
    for w in words {
        if let Some(g) = group.as_mut() {
            let (w, closes) = match w.strip_suffix(']') {
                Some(inner) => (inner.to_string(), true),
                None => (w.clone(), false),
            };
            if !w.is_empty() {
                g.push(w);
            }
            if closes {
                let g = group.take().unwrap();
                if g.first().is_some_and(|f| f.starts_with('-')) {
                    argv.extend(g); // an optional flag: checked with it given
                } // else prose, such as [case flags]
            }
            continue;
        }
        if w == "..." || w == "…" {
            continue;
        }
        if let Some(inner) = w.strip_prefix('[') {
            match inner.strip_suffix(']') {
                Some(one) if one.starts_with('-') => argv.push(one.to_string()),
                Some(_) => {}
                None => group = Some(vec![inner.to_string()]),
            }
            continue;
        }
        argv.push(w.clone());
    }
    if group.is_some() {
        return Expanded::Skipped("an unclosed [group]".to_string());
    }
    if argv
        .get(1)
        .is_some_and(|w| w == "<command>" || w == "COMMAND")
    {
        return Expanded::Argvs(
            commands
                .iter()
                .map(|c| {
                    let mut a = argv.clone();
                    a[1] = c.clone();
                    a
                })
                .collect(),
        );
    }
    if let Some(p) = argv.iter().find(|w| w.contains('<') && w.contains('>')) {
        return Expanded::Skipped(format!("the placeholder {p}"));
    }
    Expanded::Argvs(vec![argv])
}

/// The visible commands of the program.
fn command_names() -> Vec<String> {
    Cli::command()
        .get_subcommands()
        .filter(|c| !c.is_hide_set())
        .map(|c| c.get_name().to_string())
        .collect()
}

/// Whether `argv` parses: a command, or a request for help or the version.
fn parses(argv: &[String]) -> Result<(), String> {
    match Cli::try_parse_from(argv) {
        Ok(_) => Ok(()),
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => Ok(()),
        Err(e) => Err(e.render().to_string()),
    }
}

/// Every documented line with its argument vectors.
fn documented() -> Vec<(DocLine, Expanded)> {
    let commands = command_names();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    for path in doc_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        let name = path.strip_prefix(root).unwrap().display().to_string();
        for l in command_lines(&name, &text) {
            let e = expand(&shell_words(&l.text), &commands);
            all.push((l, e));
        }
    }
    all
}

#[test]
fn every_documented_command_line_parses() {
    let lines = documented();
    let mut failures = Vec::new();
    let (mut checked, mut skipped) = (0, 0);
    for (l, e) in &lines {
        match e {
            Expanded::Argvs(argvs) => {
                checked += 1;
                for argv in argvs {
                    if let Err(msg) = parses(argv) {
                        failures.push(format!(
                            "{}:{}: `{}`\n  parsed as {argv:?}\n  {}",
                            l.file,
                            l.line,
                            l.text,
                            msg.trim().replace('\n', "\n  ")
                        ));
                    }
                }
            }
            Expanded::Skipped(why) => {
                skipped += 1;
                eprintln!("skipped {}:{}: `{}` ({why})", l.file, l.line, l.text);
            }
        }
    }
    eprintln!("{checked} documented command lines checked, {skipped} skipped");
    assert!(
        failures.is_empty(),
        "{} documented command line(s) do not parse with the current flags:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The README and the guide show a few dozen; far fewer means the extraction broke.
    assert!(checked >= 30, "only {checked} command lines found");
    // The guide's pages live in docs/guide/: their commands are checked too.
    let in_guide = lines
        .iter()
        .filter(|(l, _)| l.file.starts_with("docs/guide/"))
        .count();
    assert!(
        in_guide >= 20,
        "only {in_guide} command lines found in docs/guide/"
    );
    assert!(skipped <= 2, "{skipped} lines skipped for placeholders");
}

#[test]
fn the_extraction_handles_continuations_comments_and_placeholders() {
    let text = "text\n```sh\ngelcollapse run --cells 100 \\\n  --t-end 0.5   # short\n\
                $ gelcollapse sweep ... --shard 3/8\nmake run\n```\n```\ngelcollapse not-shell\n```\n\
                ```python\ngelcollapse = 1\n```\n";
    let lines = command_lines("t.md", text);
    let texts: Vec<&str> = lines.iter().map(|l| l.text.as_str()).collect();
    assert_eq!(
        texts,
        [
            "gelcollapse run --cells 100 --t-end 0.5   # short",
            "gelcollapse sweep ... --shard 3/8"
        ]
    );
    assert_eq!(lines[0].line, 3);
    let w = |s: &str| shell_words(s);
    assert_eq!(w("a 'b c' \"d#e\" f # g"), ["a", "b c", "d#e", "f"]);
    assert_eq!(w("a b | head"), ["a", "b"]);
    assert_eq!(w("a shard-* x#y"), ["a", "shard-*", "x#y"]);
    let commands = vec!["run".to_string(), "fit".to_string()];
    let argvs = |s: &str| match expand(&w(s), &commands) {
        Expanded::Argvs(a) => a,
        Expanded::Skipped(why) => panic!("{s}: {why}"),
    };
    assert_eq!(
        argvs("gelcollapse compare --solution s.csv [--units si] [case flags]"),
        [[
            "gelcollapse",
            "compare",
            "--solution",
            "s.csv",
            "--units",
            "si"
        ]]
    );
    assert_eq!(
        argvs("gelcollapse compare [--profiles p.csv] ..."),
        [["gelcollapse", "compare", "--profiles", "p.csv"]]
    );
    assert_eq!(
        argvs("gelcollapse <command> --help"),
        [
            ["gelcollapse", "run", "--help"],
            ["gelcollapse", "fit", "--help"]
        ]
    );
    assert!(matches!(
        expand(&w("gelcollapse run --out <dir>"), &commands),
        Expanded::Skipped(_)
    ));
    // And a line that does not parse is caught.
    assert!(parses(&argvs("gelcollapse run --no-such-flag 1")[0]).is_err());
    assert!(parses(&argvs("gelcollapse run --cells 100")[0]).is_ok());
    assert!(parses(&argvs("gelcollapse run --help")[0]).is_ok());
}

/// The documented lines cheap enough to run in a test (a help text, the t = 0 velocity), run
/// in a temporary folder: each exits 0.
#[test]
fn the_short_documented_commands_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut ran = 0;
    for (l, e) in documented() {
        let Expanded::Argvs(argvs) = e else { continue };
        for argv in argvs {
            let cheap = argv
                .iter()
                .any(|w| w == "--help" || w == "-h" || w == "--version")
                || argv.get(1).is_some_and(|c| c == "velocity" || c == "docs");
            if !cheap {
                continue;
            }
            let out = common::gelcollapse()
                .current_dir(dir.path())
                .args(&argv[1..])
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}:{}: `{}` exited {:?}:\n{}",
                l.file,
                l.line,
                l.text,
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 3, "only {ran} short commands found in the docs");
}

/// GitHub's anchor of a Markdown heading: lower case, punctuation other than `-` and `_`
/// dropped, spaces to `-`.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of the headings of `text` (outside code blocks).
fn anchors(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            out.push(anchor(&line[hashes..]));
        }
    }
    out
}

/// The targets of the inline links `[text](target)` of `text` (outside code blocks and code
/// spans), with the line of each.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut in_code = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let mut in_span = false;
        let chars: Vec<char> = line.chars().collect();
        let mut k = 0;
        while k < chars.len() {
            match chars[k] {
                '`' => in_span = !in_span,
                ']' if !in_span && chars.get(k + 1) == Some(&'(') => {
                    if let Some(len) = chars[k + 2..].iter().position(|&c| c == ')') {
                        let target: String = chars[k + 2..k + 2 + len].iter().collect();
                        out.push((i + 1, target));
                        k += 2 + len;
                    }
                }
                _ => {}
            }
            k += 1;
        }
    }
    out
}

/// Every relative link of the README and the docs names a file of the repository, and its
/// `#anchor` a heading of that file: moving or renaming a page or a section cannot leave a
/// dead link behind.
#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut failures = Vec::new();
    let mut checked = 0;
    for path in doc_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        let name = path.strip_prefix(root).unwrap().display().to_string();
        for (line, target) in link_targets(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (file, frag) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let dest = if file.is_empty() {
                path.clone()
            } else {
                path.parent().unwrap().join(file)
            };
            checked += 1;
            if !dest.exists() {
                failures.push(format!("{name}:{line}: `{target}`: no such file"));
                continue;
            }
            if let Some(frag) = frag {
                let dest_text = std::fs::read_to_string(&dest).unwrap_or_default();
                if !anchors(&dest_text).iter().any(|a| a == frag) {
                    failures.push(format!("{name}:{line}: `{target}`: no heading #{frag}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} dead link(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(checked >= 40, "only {checked} relative links found");
}

#[test]
fn anchors_and_links_are_read_as_github_does() {
    assert_eq!(
        anchor(" Grid convergence: `converge`"),
        "grid-convergence-converge"
    );
    assert_eq!(anchor(" gelcollapse run"), "gelcollapse-run");
    assert_eq!(anchor(" A first run"), "a-first-run");
    let text = "# Title\n[a](b.md#x) `[c](d.md)` [e](#title)\n```\n[f](g.md)\n# Not\n```\n";
    assert_eq!(anchors(text), ["title"]);
    assert_eq!(
        link_targets(text),
        [(2, "b.md#x".to_string()), (2, "#title".to_string())]
    );
}

/// The files whose text reaches a user or a reader of the code: every source, test, doc and
/// build file of the repository (the CHANGELOG excepted: it is history).
fn product_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if p.is_dir() {
                if !name.starts_with('.') && !matches!(name, "target" | "results" | "__pycache__") {
                    walk(&p, out);
                }
            } else if ["rs", "py", "md", "toml", "sh"]
                .iter()
                .any(|x| name.ends_with(&format!(".{x}")))
                && name != "CHANGELOG.md"
            {
                out.push(p);
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = vec![root.join("Makefile"), root.join("Cargo.toml")];
    for d in [
        "src", "tests", "python", "benches", "bench", "examples", "scripts", "docs", "wrapper",
    ] {
        walk(&root.join(d), &mut out);
    }
    out.push(root.join("README.md"));
    out
}

/// The lines that name a tracker entry by number (the word, optionally plural or with `#`, then
/// digits): a reference a reader of the repository cannot look up.
fn issue_references(text: &str) -> Vec<usize> {
    let lower = text.to_lowercase();
    let mut found = Vec::new();
    for (line_no, line) in lower.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("issue") {
            let after = rest[i + 5..]
                .trim_start_matches('s')
                .trim_start_matches([' ', '#']);
            if after.starts_with(|c: char| c.is_ascii_digit()) {
                found.push(line_no + 1);
                break;
            }
            rest = &rest[i + 5..];
        }
    }
    found
}

#[test]
fn no_file_cites_an_issue_number() {
    assert_eq!(
        issue_references(
            &[
                "see I",
                "ssue 12's table\nan i",
                "ssue\ni",
                "ssues #3 and 4"
            ]
            .concat()
        ),
        [1, 3]
    );
    let mut offenders = Vec::new();
    for f in product_files() {
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue;
        };
        for line in issue_references(&text) {
            offenders.push(format!("{}:{line}", f.display()));
        }
    }
    assert!(
        offenders.is_empty(),
        "say what the issue asked for, not its number: {offenders:#?}"
    );
}
