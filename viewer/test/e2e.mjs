// Drives the preview page in headless Chromium (playwright-core, the system's chromium) as a user
// would: waits for the building, measures how much of the picture it covers, switches to the role
// view, clicks the middle of the building, then edits the recipe's style and waits for the page to
// show the rebuilt model. Prints one JSON line with what it saw; the Rust test (tests/preview.rs)
// asserts on it.
//
// node viewer/test/e2e.mjs URL RECIPE OUT_DIR NEW_STYLE
import { chromium } from 'playwright-core';
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';

const [url, recipe, out, newStyle] = process.argv.slice(2);
const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
const browser = await chromium.launch({
  executablePath,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
const result = {};
try {
  const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => window.__proxybuild && window.__proxybuild.loads >= 1, null, { timeout: 60000 });
  result.coverage = await page.evaluate(() => window.__proxybuild.coverage());
  const materials = await page.screenshot({ path: join(out, 'preview-materials.png') });
  await page.evaluate(() => window.__proxybuild.setView('roles'));
  const roles = await page.screenshot({ path: join(out, 'preview-roles.png') });
  result.roles_differ = !materials.equals(roles);
  result.legend = await page.evaluate(() => document.getElementById('legend').textContent);

  // Click the middle of the building and read the slot panel.
  const at = await page.evaluate(() => window.__proxybuild.centre());
  await page.mouse.click(at.x, at.y);
  await page.waitForFunction(() => window.__proxybuild.slot, null, { timeout: 10000 }).catch(() => {});
  result.slot = await page.evaluate(() => window.__proxybuild.slot || null);
  result.slot_panel = await page.evaluate(() => document.getElementById('slot').textContent);
  // The editor names a slot that has no component (an edge no role built): the page outlines it.
  result.unbuilt = await page.evaluate(() => window.__proxybuild.unbuiltEdge());
  await page.evaluate((slot) => window.postMessage({ type: 'proxybuild.highlight', slot }, '*'), result.unbuilt);
  await page.waitForFunction((slot) => (window.__proxybuild.marks || []).includes(slot), result.unbuilt, { timeout: 10000 }).catch(() => {});
  result.marks = await page.evaluate(() => window.__proxybuild.marks || []);
  await page.evaluate(() => window.postMessage({ type: 'proxybuild.highlight', slot: null }, '*'));
  await page.evaluate(() => window.__proxybuild.setView('materials'));
  const before = await page.screenshot();

  // Save a new style into the recipe: the page must show the rebuilt building.
  const loads = await page.evaluate(() => window.__proxybuild.loads);
  const text = readFileSync(recipe, 'utf8').replace(/^style .*$/m, `style "${newStyle}"`);
  const t0 = Date.now();
  writeFileSync(recipe, text);
  await page.waitForFunction((n) => window.__proxybuild.loads > n, loads, { timeout: 20000 });
  result.reload_ms = Date.now() - t0;
  const after = await page.screenshot({ path: join(out, 'preview-after-edit.png') });
  result.edit_differs = !before.equals(after);
  result.coverage_after = await page.evaluate(() => window.__proxybuild.coverage());
  result.page_errors = errors;
  result.status = await page.evaluate(() => document.getElementById('status').textContent);
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
