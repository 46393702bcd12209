//! The README as a newcomer reads it: every command's line names exactly the options its
//! `--help` lists, and every page it links to exists.

use std::collections::BTreeSet;

use hand_tests::{bin, root};

/// The `--long` options named in `text`.
fn long_options(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        let tail = &rest[i + 2..];
        let end = tail
            .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'))
            .unwrap_or(tail.len());
        if end > 0 {
            out.insert(format!("--{}", &tail[..end]));
        }
        rest = &tail[end..];
    }
    out
}

/// The options `hand WORDS --help` lists (but those every command has).
fn help_options(words: &[&str]) -> BTreeSet<String> {
    let o = std::process::Command::new(bin("hand"))
        .args(words)
        .arg("--help")
        .output()
        .unwrap();
    assert!(o.status.success(), "hand {words:?} --help");
    let text = String::from_utf8_lossy(&o.stdout);
    let mut out = BTreeSet::new();
    for line in text.lines().map(str::trim_start) {
        // `-c, --config <FILE>  What it is…`: the option is the line's first word with `--`.
        if line.starts_with('-') {
            if let Some(word) = line.split_whitespace().find(|w| w.starts_with("--")) {
                out.extend(long_options(word));
            }
        }
    }
    for common in ["--help", "--version", "--verbose", "--quiet"] {
        out.remove(common);
    }
    out
}

#[test]
fn every_command_line_of_the_readme_names_the_options_of_its_help() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let start = readme.find("## Commands").unwrap();
    let end = start + readme[start..].find("## Exit codes").unwrap();
    let mut checked = 0;
    for row in readme[start..end]
        .lines()
        .filter(|l| l.starts_with("| `hand "))
    {
        let cell = row.split("` |").next().unwrap().trim_start_matches("| `");
        let words: Vec<&str> = cell
            .split_whitespace()
            .skip(1)
            .take_while(|w| w.chars().all(|c| c.is_ascii_lowercase() || c == '-'))
            .filter(|w| !w.starts_with('-'))
            .collect();
        assert_eq!(
            long_options(cell),
            help_options(&words),
            "README's line of `hand {}` and its --help",
            words.join(" ")
        );
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} command lines");
}

#[test]
fn every_page_the_readme_and_the_docs_link_to_exists() {
    let mut pages = vec![root().join("README.md")];
    for e in std::fs::read_dir(root().join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            pages.push(p);
        }
    }
    for page in pages {
        let text = std::fs::read_to_string(&page).unwrap();
        let dir = page.parent().unwrap();
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            let tail = &rest[i + 2..];
            let end = tail.find(')').unwrap();
            let target = tail[..end].split('#').next().unwrap();
            if !target.is_empty() && !target.contains("://") {
                assert!(
                    dir.join(target).exists(),
                    "{} links to {target}, which does not exist",
                    page.display()
                );
            }
            rest = &tail[end..];
        }
    }
}
