#!/usr/bin/env python3
"""Writes docs/styles.md from the rule files: every shipped style (rules/styles/*.toml) with the
phrases that choose it, its materials and its facade rhythm, and every modifier phrase
(rules/modifiers.toml) with what it sets. Run from the repository root after changing a rule
file; tests/attributes.rs checks that the page is the one this script writes."""
import os, sys, tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load(path):
    with open(os.path.join(ROOT, path), "rb") as f:
        return tomllib.load(f)


def code(words):
    return ", ".join(f"`{w}`" for w in words) if words else "—"


def main():
    files = sorted(f for f in os.listdir(os.path.join(ROOT, "rules/styles")) if f.endswith(".toml"))
    styles = [(f, load(f"rules/styles/{f}")) for f in files]
    mods = load("rules/modifiers.toml").get("modifier", [])
    out = [
        "# Styles and the words the offline rules understand",
        "",
        "Written by `python3 tools/styles_doc.py` from `rules/styles/*.toml` and",
        "`rules/modifiers.toml`; do not edit by hand. How the text is read (whole words, negation,",
        "later phrases winning) is in `docs/recipes.md`; `proxybuild attributes TEXT` shows what a",
        "text gives and why.",
        "",
        f"## {len(styles)} styles",
        "",
        "A style is chosen by the phrases below: the style with the most of its phrases in the",
        "text wins; between as many, the one whose phrases have more words (\"gothic revival\" over",
        "\"gothic\"); then the first file. `default` applies when none appears. `--styles DIR` adds",
        "styles from a folder, and a file with a shipped style's name replaces it.",
        "",
        "| style | file | chosen by | walls | roof | windows | storey / bay (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for f, s in styles:
        roles = s.get("roles", {})
        def mats(role):
            r = roles.get(role, {})
            return ", ".join(r.get("materials", [])) or "—"
        roof = roles.get("sloped_roof", {}).get("params", {}).get("covering")
        roof = f"{roof} ({mats('sloped_roof')})" if roof else mats("flat_roof")
        win = roles.get("window", {}).get("params", {})
        win = f"{win.get('head_profile', '—')} head, {mats('window')}" if win else "—"
        fac = s.get("facade", {})
        rhythm = f"{fac['storey_m']} / {fac['bay_m']}" if "storey_m" in fac and "bay_m" in fac else "—"
        out.append(
            f"| {s['name']} | `{f}` | {code(s.get('phrases', []))} | {mats('empty_wall')} | {roof} | {win} | {rhythm} |"
        )
    out += [
        "",
        f"## {len(mods)} modifiers",
        "",
        "Phrases that set parameters whatever the style; `no`, `without`, `not`, `never` or `non`",
        "within three words before a phrase applies its negation instead.",
        "",
        "| phrases | sets | negated |",
        "|---|---|---|",
    ]
    for m in mods:
        sets = ", ".join(f"`{k} = {v}`".replace("True", "true").replace("False", "false") for k, v in m.get("set", {}).items())
        neg = ", ".join(f"`{k} = {v}`".replace("True", "true").replace("False", "false") for k, v in m.get("negated", {}).items())
        out.append(f"| {code(m.get('phrases', []))} | {sets or '—'} | {neg or '—'} |")
    text = "\n".join(out) + "\n"
    target = os.path.join(ROOT, "docs/styles.md")
    if "--check" in sys.argv:
        with open(target, encoding="utf-8") as f:
            if f.read() != text:
                print("docs/styles.md is out of date: run python3 tools/styles_doc.py", file=sys.stderr)
                return 1
        return 0
    with open(target, "w", encoding="utf-8") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
