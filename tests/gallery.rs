//! The README's gallery cannot go stale: the figures' scenarios and campaign are run
//! again and must give exactly what the committed sidecar (`docs/figures/gallery.toml`)
//! says their figures show — the modes, every switch time and harvest time to the
//! tick, the run length; the campaign's outcome mix and human time per cell — and the
//! README must state each run's length and the campaign's human time. With
//! `VINEBENCH_BLESS_GALLERY=1` the test instead redraws the figures and rewrites the
//! sidecar (the gallery's one command).

use std::path::Path;

use vinebench::gallery;

#[test]
fn the_gallery_shows_what_the_scenarios_do_now() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bless = std::env::var_os("VINEBENCH_BLESS_GALLERY").is_some_and(|v| v == "1");
    let figures_dir = root.join(gallery::FIGURES_DIR);
    let draw = bless.then_some(figures_dir.as_path());
    let facts = gallery::run_all(root, draw).unwrap_or_else(|e| panic!("{e}"));
    let campaign = gallery::run_campaign(root, draw).unwrap_or_else(|e| panic!("{e}"));
    let now = gallery::sidecar_text(&facts, &campaign);
    if bless {
        let path =
            gallery::write_sidecar(root, &facts, &campaign).unwrap_or_else(|e| panic!("{e}"));
        eprintln!(
            "written: {} and the figures in {}",
            path.display(),
            figures_dir.display()
        );
    }
    let committed = std::fs::read_to_string(root.join(gallery::SIDECAR))
        .unwrap_or_else(|e| format!("(no committed sidecar: {e})"));
    if committed != now {
        let diff: Vec<String> = committed
            .lines()
            .zip(now.lines())
            .filter(|(a, b)| a != b)
            .take(8)
            .map(|(a, b)| format!("  committed: {a}\n  now:       {b}"))
            .collect();
        panic!(
            "the gallery is stale: {} no longer matches what its scenarios do \
             (first differing lines below). Regenerate the figures and the sidecar with\n  \
             {}\nlook at them, and update the README's figure text.\n{}\n\nnow:\n{now}",
            gallery::SIDECAR,
            gallery::BLESS_COMMAND,
            diff.join("\n")
        );
    }
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    for f in &facts {
        let line = readme
            .lines()
            .find(|l| l.contains(&format!("`{}`", f.scenario)) && l.contains("Fig."))
            .unwrap_or_else(|| panic!("the README introduces no figure of `{}`", f.scenario));
        let phrase = gallery::readme_phrase(f);
        assert!(
            line.contains(&phrase),
            "the README's sentence on `{}` must say `{phrase}` (modes {}): {line}",
            f.scenario,
            f.modes()
        );
        assert!(
            readme.contains(&format!("]({})", f.png)),
            "the README does not show {}",
            f.png
        );
    }
    let phrase = gallery::campaign_readme_phrase(&campaign);
    assert!(
        readme.contains(&phrase),
        "the README's campaign text must say `{phrase}` (its human time over all trials)"
    );
}
