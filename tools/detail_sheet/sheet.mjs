// Composes the renders under WS into one picture: a row per style, a column per level of detail.
import { chromium } from '../../viewer/node_modules/playwright-core/index.mjs';
import fs from 'node:fs';
const [ws, out, title] = process.argv.slice(2);
const styles = ['medieval', 'gothic', 'victorian', 'bauhaus', 'neoclassical', 'japanese'];
const levels = ['low', 'medium', 'high'];
const tris = JSON.parse(fs.readFileSync(`${ws}/tris.json`, 'utf8'));
let html = `<html><body style="margin:0;background:#fafafc;font:15px sans-serif"><h3 style="margin:8px 12px">${title}</h3><table style="border-collapse:collapse">`;
html += '<tr><td></td>' + levels.map((l) => `<th>${l}</th>`).join('') + '</tr>';
for (const s of styles) {
  html += `<tr><th style="padding:0 8px;text-align:right">${s}</th>`;
  for (const l of levels) {
    const png = fs.readFileSync(`${ws}/${s}_${l}.png`).toString('base64');
    html += `<td style="padding:2px;text-align:center"><img src="data:image/png;base64,${png}"><br>${tris[`${s}_${l}`]} triangles</td>`;
  }
  html += '</tr>';
}
html += '</table></body></html>';
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox'] });
const page = await browser.newPage({ viewport: { width: 400, height: 300 } });
await page.setContent(html);
await page.screenshot({ path: out, fullPage: true });
await browser.close();
