#!/usr/bin/env python3
"""Writes docs/styles.md from the rule files: every shipped style (rules/styles/*.toml) with the
phrases that choose it, its materials, colours and facade rhythm, every modifier phrase
(rules/modifiers.toml) with what it sets, and the colour words (rules/colours.toml). Run from the repository root after changing a rule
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
        "later phrases winning) is in `docs/recipes.md`; `proxybuild attributes RECIPE` shows what",
        "its style text gives and why, and says which words matched nothing (`style-unmatched`).",
        "",
        f"## {len(styles)} styles",
        "",
        "A style is chosen by the phrases below: the style with the most of its phrases in the",
        "text wins, a phrase that is also a modifier's (`thatched`) or a kind of building (`church`,",
        "`palace`) counting only after the others (\"a victorian terrace with a thatched roof\" is",
        "victorian, with thatch; \"a romanesque church\" romanesque); between as many, the one whose",
        "phrases have more words (\"gothic revival\" over \"gothic\"); then the first",
        "file. `default` applies when none appears. `--styles DIR` adds styles from a folder, and a",
        "file with a shipped style's name replaces it. The colours are the style's defaults (walls,",
        "roof, windows); a colour in the text replaces them, and a style colour is dropped when the",
        "text or a pin changes the material it was chosen for.",
        "",
        "| style | file | chosen by | walls | roof | windows | colours | storey / bay (m) |",
        "|---|---|---|---|---|---|---|---|",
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
        cols = s.get("colours", {})
        roofc = cols.get("sloped_roof", cols.get("flat_roof"))
        colours = " ".join(f"`{c}`" for c in [cols.get("empty_wall"), roofc, cols.get("window")] if c) or "—"
        out.append(
            f"| {s['name']} | `{f}` | {code(s.get('phrases', []))} | {mats('empty_wall')} | {roof} | {win} | {colours} | {rhythm} |"
        )
    out += [
        "",
        f"## {len(mods)} modifiers",
        "",
        "Phrases that set parameters whatever the style; `no`, `without`, `not`, `never` or `non`",
        "within three words before a phrase applies its negation instead. Later phrases win; a",
        "phrase inside a longer one that also matched is the longer one's where both set the same",
        "thing (\"pointed arched windows\" are pointed, not also arched; \"many small windows\"",
        "keeps the small panes of \"small windows\").",
        "",
        "| phrases | sets | negated |",
        "|---|---|---|",
    ]
    for m in mods:
        sets = ", ".join(f"`{k} = {v}`".replace("True", "true").replace("False", "false") for k, v in m.get("set", {}).items())
        neg = ", ".join(f"`{k} = {v}`".replace("True", "true").replace("False", "false") for k, v in m.get("negated", {}).items())
        out.append(f"| {code(m.get('phrases', []))} | {sets or '—'} | {neg or '—'} |")
    lex = load("rules/colours.toml")
    out += [
        "",
        "## Colours",
        "",
        "A colour goes to the part it names: the part after it, up to two words on (\"blue",
        "shutters\", \"a red painted door\", \"red brick walls\"), or the part before it joined by",
        "`in`, `painted`, `is`, `are`, `of`, `coloured` (\"walls painted white\", \"shutters in sage",
        "green\"). \"blue and white shutters\" gives both to the shutters (the later wins). `#rrggbb`",
        "or `#rgb` works anywhere a name does; negation works as for modifiers (\"no red door\"). A",
        "colour that names no part sets nothing and is reported. The GLB's materials take the",
        "colour (glass keeps its own); recipes pin it as `window.shutter_colour = navy_blue` or",
        "`opening.colour = \"#2a4b8d\"` (`none`: the material's own colour).",
        "",
        f"**{len(lex['names'])} names:** " + ", ".join(f"{k} `{v}`" for k, v in lex["names"].items()),
        "",
        "**Shades** (before a name): " + ", ".join(
            f"{k} ({'darker' if v['towards'] == '#000000' else 'lighter'} by {v['amount']})" for k, v in lex["shades"].items()
        ),
        "",
        "| part words | colour parameters |",
        "|---|---|",
    ]
    by_params = {}
    for k, v in lex["parts"].items():
        by_params.setdefault(", ".join(f"`{p}`" for p in v), []).append(k)
    for params, words in by_params.items():
        out.append(f"| {code(words)} | {params} |")
    if lex.get("infill"):
        out += [
            "",
            "A frame with an infill takes two colours: of two or more joined by \"and\" before it, the",
            "last is the infill's (\"black and white timber framing\": black timbers, white walls",
            "between them); one colour alone is the frame's.",
            "",
            "| frame words | the last colour's parameters |",
            "|---|---|",
        ]
        for k, v in lex["infill"].items():
            out.append(f"| {code([k])} | {', '.join(f'`{p}`' for p in v)} |")
    props = load("rules/proportions.toml")
    out += [
        "",
        "## Proportions and counts",
        "",
        "An adjective up to two words before a part (\"large arched windows\", \"slender",
        "columns\") multiplies the style's values (kept inside each parameter's range) or the",
        "facade rhythm coarse walls are cut to; where a modifier's phrase already holds the",
        "adjective (\"tall windows\"), the modifier's values are used instead. A number before a",
        "noun sets a count (\"three-storey\": the eaves height over three; \"two mullions\": three",
        "panes across). Negated ones do nothing. From `rules/proportions.toml`.",
        "",
        "| adjectives | parts | multiplies |",
        "|---|---|---|",
    ]
    for p in props.get("proportion", []):
        eff = [f"`{k}` ×{v}" for k, v in p.get("scale", {}).items()]
        eff += [f"facade `{k}` ×{v}" for k, v in p.get("facade", {}).items()]
        out.append(f"| {code(p['adjectives'])} | {code(p['parts'])} | {', '.join(eff)} |")
    out += ["", "| a number before | sets |", "|---|---|"]
    for c in props.get("count", []):
        off = c.get("offset", 0)
        out.append(f"| {code(c['words'])} | `{c['sets']}`{f' (the number + {off})' if off else ''} |")
    out += [
        "",
        "## Words the lexicon lacks: the semantic fallback",
        "",
        "A word (or two adjacent words) that none of the above takes, and that is not a small word",
        "or a part's own name, is compared with every style's and modifier's phrases by a static",
        "embedding table distilled from all-MiniLM-L6-v2 (`rules/semantic/`, model2vec format, 7.8",
        "MB, compiled in; `tools/distill_static.py` makes it). A phrase that shares one of its",
        "words is never its nearest. At a cosine of 0.70 or more to a style's phrase it selects that",
        "style, when no style phrase matched (\"a house in paris\" is haussmann, nearest",
        "\"parisian\", 0.80); at 0.68 or more to a modifier's phrase it applies the modifier",
        "(\"timberframe\" turns the beams and braces on, nearest \"timber frame\", 0.92), negated as",
        "phrases are. The evidence says so: `beam.active from \"timberframe\" (nearest: \"timber",
        "frame\", 0.92)`. On 107 words no rule holds, 12 are answered and none wrongly (the test",
        "`the_semantic_fallback_is_right_where_it_answers`); what stays unanswered is listed as",
        "unmatched. Add phrases to a style for words it should know for certain.",
        "",
        "## Adding a style",
        "",
        "Write `rules/styles/NAME.toml` (shipped: add it to `SHIPPED_STYLES` in",
        "`src/attrs/rules.rs`; your own: a folder passed with `--styles DIR`) with `name`,",
        "`description`, `phrases` (lower case, whole words; prefer phrases no other style has),",
        "`[roles.ROLE]` tables (`family`, `materials`, `style_tags`, `params` checked against",
        "`rules/params.toml`, `active = false` to leave a role out), an optional `[facade]`",
        "(`storey_m`, `bay_m`, `window_share`, `window_height_m`) and an optional `[colours]` (a role",
        "or `shutters` → a colour name or `#rrggbb`). Every value is checked when the rules are read",
        "and an error names the file. Then run `python3 tools/styles_doc.py` and",
        "`cargo test --test attributes`.",
    ]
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
