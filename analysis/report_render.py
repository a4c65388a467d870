"""Rendering the report context as one self-contained HTML page (figures inlined) and Markdown."""

from __future__ import annotations

import base64
import html
import shutil
from pathlib import Path

import jinja2

from ampbench.analysis.report_toc import html_with_toc, markdown_with_toc

HTML = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{{ title }}</title>
<style>
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
th { background: #eee; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
.note { background: #fff7e0; border-left: 4px solid #e0a800; padding: 0.4em 0.8em; margin: 0.5em 0; }
</style></head><body>
<h1>{{ title }}</h1>
<p>Generated {{ generated }} from {{ folders | join(", ") }}.</p>
{% for n in notes %}<p class="note">{{ n }}</p>{% endfor %}
{% if summary %}{{ summary | md }}{% endif %}
{% if runs %}
<h2>Groups and the configs that differ between them</h2>
{% if config["keys"] %}<table><tr><th>config key</th>{% for g in config["groups"] %}<th>{{ g }}</th>{% endfor %}</tr>
<tr><td><i>runs (seeds)</i></td>{% for n in config["n"] %}<td>{{ n }}</td>{% endfor %}</tr>
{% for r in config["rows"] %}<tr><td>{{ r.key }}</td>{% for v in r["values"] %}<td>{{ v }}</td>{% endfor %}</tr>{% endfor %}</table>
{% else %}<p>All runs share one configuration (seeds are the replicates).</p>{% endif %}
<h2>Learning curves</h2>
<p>The paper's metric: each seed's curve is linearly interpolated onto a common grid (x = {{ cfg.x }}{% if cfg.grid_step %}, every {{ cfg.grid_step }}{% endif %}),
{% if cfg.normalise %}globally normalised (min–max over all groups and seeds of the metric), {% endif %}
then averaged over seeds; the band is the population standard deviation (1/N). Exported as <code>{{ csv }}</code>.</p>
{% for m in metrics %}
<h3>{{ m.title }}</h3>
<figure><img src="{{ m.figure.path | datauri }}" alt="{{ m.figure.title }}"><figcaption>{{ m.figure.title }}; raw range {{ m.bounds }}.</figcaption></figure>
<table><tr><th>group</th><th>runs</th><th>IQM of final {{ m.metric }}</th><th>{{ (cfg.confidence * 100) | round | int }} % CI (stratified bootstrap)</th>
<th>reached {{ m.threshold }}</th><th>median steps to it</th><th>median wall time to it (s)</th></tr>
{% for r in m.rows %}<tr><td>{{ r.group }}</td><td>{{ r.n }}</td><td>{{ r.iqm }}</td><td>{{ r.ci }}</td><td>{{ r.reached }}</td><td>{{ r.steps }}</td><td>{{ r.wall }}</td></tr>{% endfor %}</table>
{% if m.poi.groups %}<p>Probability of improvement P(row &gt; column) of final {{ m.metric }} (ties count half), with bootstrap CI:</p>
<table><tr><th></th>{% for g in m.poi.groups %}<th>{{ g }}</th>{% endfor %}</tr>
{% for r in m.poi.rows %}<tr><th>{{ r.group }}</th>{% for c in r.cells %}<td>{{ c }}</td>{% endfor %}</tr>{% endfor %}</table>{% endif %}
{% endfor %}
<h2>Gait analysis</h2>
<p>From the eval rollouts (eval.npz) against the reference clips: gait cycles cut at front-left touchdowns;
stance when the contact force exceeds {{ cfg.contact_force_threshold }} N (rollouts) or the foot is lower than
{{ cfg.ref_height_threshold }} m (reference); the first {{ cfg.settle_time }} s after each command change are skipped.</p>
{% for g in gait %}<h3>{{ g.group }}</h3>
{% for n in g.notes %}<p class="note">{{ n }}</p>{% endfor %}
{% for f in g.figures %}<figure><img src="{{ f.path | datauri }}" alt="{{ f.title }}"><figcaption>{{ f.title }}</figcaption></figure>{% endfor %}
{% if g.rows %}<table><tr><th>gait</th><th>quantity</th><th>policy (mean ± std over cycles)</th><th>reference</th></tr>
{% for r in g.rows %}<tr><td>{{ r.gait }}</td><td>{{ r.quantity }}</td><td>{{ r.policy }}</td><td>{{ r.reference }}</td></tr>{% endfor %}</table>{% endif %}
{% endfor %}
<h2>Runs</h2>
<table><tr><th>run</th><th>group</th><th>seed</th><th>status</th><th>rows</th><th>last step</th><th>wall time (s)</th><th>eval.npz</th></tr>
{% for r in runs %}<tr><td>{{ r.name }}</td><td>{{ r.group }}</td><td>{{ r.seed }}</td><td>{{ r.status }}</td><td>{{ r.rows }}</td><td>{{ r.step }}</td><td>{{ r.wall }}</td><td>{{ r.eval }}</td></tr>{% endfor %}</table>
{% endif %}
{% for s in sweeps %}<h2>Sweep sensitivity: {{ s.folder }}</h2>
{% for f in s.figures %}<figure><img src="{{ f.path | datauri }}" alt="{{ f.title }}"><figcaption>{{ f.title }}</figcaption></figure>{% endfor %}
{% if s.markdown %}{{ s.markdown | md }}{% else %}<p class="note">no sensitivity.md in this sweep folder</p>{% endif %}
{% endfor %}
</body></html>
"""

MD = r"""# {{ title }}

Generated {{ generated }} from {{ folders | join(", ") }}.
{% for n in notes %}
> {{ n }}
{% endfor %}
{% if summary %}
{{ summary }}{% endif %}
{% if runs %}
## Groups and the configs that differ between them
{% if config["keys"] %}
| config key |{% for g in config["groups"] %} {{ g }} |{% endfor %}
|---|{% for g in config["groups"] %}---|{% endfor %}
| *runs (seeds)* |{% for n in config["n"] %} {{ n }} |{% endfor %}
{% for r in config["rows"] %}| {{ r.key }} |{% for v in r["values"] %} {{ v }} |{% endfor %}
{% endfor %}{% else %}
All runs share one configuration (seeds are the replicates).
{% endif %}
## Learning curves

Each seed interpolated onto a common grid (x = {{ cfg.x }}), {% if cfg.normalise %}globally min–max normalised, {% endif %}mean ± population std over seeds; data in `{{ csv }}`.
{% for m in metrics %}
### {{ m.title }}

![{{ m.figure.title }}]({{ m.figure.path | rel }})

| group | runs | IQM of final {{ m.metric }} | CI | reached {{ m.threshold }} | median steps | median wall time (s) |
|---|---|---|---|---|---|---|
{% for r in m.rows %}| {{ r.group }} | {{ r.n }} | {{ r.iqm }} | {{ r.ci }} | {{ r.reached }} | {{ r.steps }} | {{ r.wall }} |
{% endfor %}{% if m.poi.groups %}
Probability of improvement P(row > column):

| |{% for g in m.poi.groups %} {{ g }} |{% endfor %}
|---|{% for g in m.poi.groups %}---|{% endfor %}
{% for r in m.poi.rows %}| {{ r.group }} |{% for c in r.cells %} {{ c }} |{% endfor %}
{% endfor %}{% endif %}{% endfor %}
## Gait analysis
{% for g in gait %}
### {{ g.group }}
{% for n in g.notes %}
> {{ n }}
{% endfor %}{% for f in g.figures %}
![{{ f.title }}]({{ f.path | rel }})
{% endfor %}{% if g.rows %}
| gait | quantity | policy | reference |
|---|---|---|---|
{% for r in g.rows %}| {{ r.gait }} | {{ r.quantity }} | {{ r.policy }} | {{ r.reference }} |
{% endfor %}{% endif %}{% endfor %}
## Runs

| run | group | seed | status | rows | last step | wall time (s) | eval.npz |
|---|---|---|---|---|---|---|---|
{% for r in runs %}| {{ r.name }} | {{ r.group }} | {{ r.seed }} | {{ r.status }} | {{ r.rows }} | {{ r.step }} | {{ r.wall }} | {{ r.eval }} |
{% endfor %}{% endif %}{% for s in sweeps %}
## Sweep sensitivity: {{ s.folder }}
{% for f in s.figures %}
![{{ f.title }}]({{ f.path | rel }})
{% endfor %}
{{ s.markdown }}
{% endfor %}
"""


def _datauri(path: Path) -> str:
    """A PNG as a base64 data URI, so the page needs no files beside it."""
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _markdown_html(text: str) -> str:
    """Markdown (e.g. sensitivity.md) as HTML with raw HTML disabled (markdown-it ships with rich)."""
    from markdown_it import MarkdownIt
    from markupsafe import Markup

    return Markup(MarkdownIt("commonmark", {"html": False}).enable("table").render(text))


def _md_text(value):
    """Every value put into report.md: HTML special characters escaped."""
    return html.escape(value, quote=False) if isinstance(value, str) else value


def write_html(ctx: dict, path: Path) -> Path:
    """The self-contained HTML page."""
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    env.filters.update(datauri=_datauri, md=_markdown_html)
    path.write_text(html_with_toc(env.from_string(HTML).render(**ctx)))
    return path


def write_markdown(ctx: dict, path: Path) -> Path:
    """report.md next to figures/; figures from elsewhere (sweep folders) are copied into it."""
    out = path.parent

    def rel(p: Path) -> str:
        p = Path(p)
        try:
            return p.resolve().relative_to(out.resolve()).as_posix()
        except ValueError:
            dest = out / "figures" / f"sweep_{p.parent.name}_{p.name}"
            shutil.copyfile(p, dest)
            return dest.relative_to(out).as_posix()

    # Markdown viewers render raw HTML: a config value such as `<img src=x onerror=...>` (a tag,
    # an experiment name) is shown as text, as report.html's autoescape does. `&lt;` reads `<`.
    env = jinja2.Environment(
        autoescape=False, undefined=jinja2.StrictUndefined, trim_blocks=False, finalize=_md_text
    )
    env.filters.update(rel=rel)
    path.write_text(markdown_with_toc(env.from_string(MD).render(**ctx)))
    return path
