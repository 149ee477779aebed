"""``/``: a small server-rendered page — upload form, recordings, links to reports."""

from __future__ import annotations

import html
import time

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from imunoise import __version__
from imunoise.service.deps import settings_of, store_of

router = APIRouter(tags=["pages"])

_SCRIPT = """
<script>
document.getElementById('upload').addEventListener('submit', async function (ev) {
  ev.preventDefault();
  const form = new FormData(ev.target);
  const token = form.get('token'); form.delete('token');
  for (const [k, v] of Array.from(form.entries())) { if (v === '') form.delete(k); }
  const headers = token ? {'Authorization': 'Bearer ' + token} : {};
  const out = document.getElementById('result');
  out.textContent = 'uploading...';
  const r = await fetch('recordings', {method: 'POST', body: form, headers: headers});
  const body = await r.json();
  out.textContent = r.ok ? 'stored; analysis started' : ('error ' + r.status + ': ' +
                                                         body.detail);
  if (r.ok) { setTimeout(function () { location.reload(); }, 1500); }
});
</script>
"""


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
def index(request: Request) -> HTMLResponse:
    """The service's home page."""
    esc = html.escape
    rows = []
    for rec in store_of(request).list_recordings():
        job = rec.get("job") or {}
        status = job.get("status", "-")
        links = ""
        if status == "succeeded":
            rid = rec["id"]
            links = (f'<a href="recordings/{rid}/report">report</a> · '
                     f'<a href="recordings/{rid}/analysis">analysis JSON</a> · '
                     f'<a href="recordings/{rid}/kalibr.yaml">kalibr.yaml</a>')
        elif status == "failed":
            links = f'<span class="err">{esc(str(job.get("error") or ""))}</span>'
        elif status in ("queued", "running"):
            links = f"{100 * float(job.get('progress') or 0):.0f} %"
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(rec["created"]))
        rows.append(
            f"<tr><td>{esc(rec['name'])}</td><td>{when} UTC</td>"
            f"<td>{int(rec['n_samples'])} × {len(rec['names'])} @ {float(rec['rate_hz']):g} Hz"
            f"</td><td>{esc(status)}</td><td>{links}</td></tr>")
    token_field = ('<label>API token <input type="password" name="token"></label>'
                   if settings_of(request).api_token else "")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>imunoise</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1100px}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px}}
.err{{color:#a00}}label{{margin-right:1em}}</style></head><body>
<h1>imunoise</h1>
<p>Upload a static IMU recording (CSV/TSV/text, .npy, .npz); the Allan family, noise terms, a
report and Kalibr's imu.yaml are computed in the background. API: <a href="docs">/docs</a>.</p>
<form id="upload" enctype="multipart/form-data">
<input type="file" name="file" required>
<label>name <input name="name"></label>
<label>rate [Hz] <input name="rate" size="6"></label>
<label>gyro unit <input name="gyro_unit" size="6"></label>
<label>accel unit <input name="accel_unit" size="6"></label>
<label>gaps <select name="gaps"><option>refuse</option><option>split</option>
<option>fill</option></select></label>
{token_field}
<button type="submit">upload</button> <span id="result"></span>
</form>
<h2>Recordings</h2>
<table id="recordings"><tr><th>name</th><th>uploaded</th><th>samples</th><th>analysis</th>
<th>results</th></tr>
{''.join(rows) or '<tr><td colspan="5">none yet</td></tr>'}
</table>
<p>imunoise {esc(__version__)}</p>
{_SCRIPT}
</body></html>"""
    return HTMLResponse(page)
