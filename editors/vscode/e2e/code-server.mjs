// The extension in a real VS Code: code-server (VS Code's workbench, from npm) in headless
// Chromium, driven by playwright-core (from viewer/node_modules). Opens a broken recipe and reads
// the status bar's error count, runs "proxybuild: Open Preview to the Side", waits for the
// building in the webview, clicks a component and reads where the editor's cursor went, then opens
// another recipe and waits for the preview to follow it. Prints one JSON line; tests/vscode.rs
// asserts on it.
//
// node editors/vscode/e2e/code-server.mjs URL RECIPE_NAME OUT_DIR RECIPE_PATH FIXED_TEXT OTHER_RECIPE
import { writeFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { join } from 'node:path';

const require = createRequire(new URL('../../../viewer/package.json', import.meta.url));
const { chromium } = require('playwright-core');
const [url, recipeName, out, recipePath, fixedText, otherRecipe] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
const result = {};
let page = null;
const step = (s) => { result.step = s; process.stderr.write(`step: ${s}\n`); };
try {
  page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  // The viewer frame that has drawn a building and whose title passes `want`.
  const findViewer = async (want, ms) => {
    const deadline = Date.now() + ms;
    while (Date.now() < deadline) {
      for (const f of page.frames()) {
        try {
          const title = await f.evaluate(() => (window.__proxybuild && window.__proxybuild.loads >= 1
            ? document.getElementById('title').textContent : null));
          if (title !== null && want(title)) return f;
        } catch { /* a frame still loading or cross-origin-blocked */ }
      }
      await page.waitForTimeout(500);
    }
    return null;
  };
  const openFile = async (name) => {
    await page.keyboard.press('Control+P');
    await page.waitForTimeout(500);
    await page.keyboard.type(name);
    await page.waitForSelector(`.quick-input-list .monaco-list-row[aria-label*="${name}"]`, { timeout: 30000 });
    await page.keyboard.press('Enter');
  };
  step('workbench');
  await page.goto(url);
  await page.waitForSelector('.monaco-workbench', { timeout: 90000 });
  await page.waitForTimeout(3000);
  step('open recipe');
  await openFile(recipeName);
  step('diagnostics');
  const errors = page.locator('[aria-label^="Errors: "]').first();
  await page.waitForFunction(() => [...document.querySelectorAll('[aria-label]')]
    .some((e) => /^Errors: [1-9]/.test(e.getAttribute('aria-label'))), null, { timeout: 60000 });
  result.errors_label = await page.evaluate(() => [...document.querySelectorAll('[aria-label]')]
    .map((e) => e.getAttribute('aria-label')).find((l) => /^Errors: /.test(l)));
  await page.screenshot({ path: join(out, 'vscode-diagnostics.png') });
  // Fixed on disk (another tool saving it): the editor reloads it and the preview builds it.
  writeFileSync(recipePath, fixedText);
  step('open preview');
  await page.keyboard.press('F1');
  await page.waitForTimeout(500);
  await page.keyboard.type('proxybuild: Open Preview to the Side');
  await page.waitForSelector('.quick-input-list .monaco-list-row[aria-label*="Open Preview to the Side"]', { timeout: 30000 });
  await page.keyboard.press('Enter');
  step('webview');
  const viewer = await findViewer(() => true, 60000);
  if (!viewer) throw new Error('the webview never drew the building');
  result.coverage = await viewer.evaluate(() => window.__proxybuild.coverage());
  await page.screenshot({ path: join(out, 'vscode-preview.png') });
  step('click');
  const frameEl = await viewer.frameElement();
  const box = await frameEl.boundingBox();
  // The frame's own offset inside the outer webview frames is in box already (page coordinates).
  const at = await viewer.evaluate(() => window.__proxybuild.centre());
  await page.mouse.click(box.x + at.x, box.y + at.y);
  await page.waitForTimeout(3000);
  result.slot = await viewer.evaluate(() => window.__proxybuild.slot || null);
  result.cursor = await page.evaluate(() => [...document.querySelectorAll('[aria-label]')]
    .map((e) => e.getAttribute('aria-label')).find((l) => /^Ln \d+, Col \d+/.test(l)) || null);
  result.quick_pick = await page.evaluate(() => {
    const w = document.querySelector('.quick-input-widget');
    if (!w || w.style.display === 'none') return null;
    return [...w.querySelectorAll('.monaco-list-row')].map((r) => r.getAttribute('aria-label'));
  });
  await page.screenshot({ path: join(out, 'vscode-after-click.png') });
  // No line named the slot: take the offered `face N = role`, then click it again; now the
  // editor's cursor goes to that line.
  if (result.quick_pick) {
    step('insert');
    await page.keyboard.press('Enter');
    await page.waitForTimeout(3000);
    await page.mouse.click(box.x + at.x, box.y + at.y);
    await page.waitForTimeout(3000);
    // The editor's cursor line: its highlighted line number (the status bar's `Ln N, Col M` is
    // hidden while the webview has the focus).
    result.cursor_line_after_insert = await page.evaluate(() => {
      const n = document.querySelector('.editor-instance .line-numbers.active-line-number');
      return n ? Number(n.textContent.trim()) : null;
    });
    result.editor_text = await page.evaluate(() => document.querySelector('.view-lines')?.innerText ?? null);
    await page.screenshot({ path: join(out, 'vscode-after-insert.png') });
  }
  if (otherRecipe) {
    // Another recipe in the editor: the one preview panel follows it.
    step('follow');
    // The focus back in the workbench (a click left it inside the viewer's frame).
    await page.locator('.monaco-editor .view-lines').first().click();
    await openFile(otherRecipe);
    const other = await findViewer((t) => t.endsWith(otherRecipe), 60000);
    if (!other) throw new Error(`the preview did not follow to ${otherRecipe}`);
    result.followed_title = await other.evaluate(() => document.getElementById('title').textContent);
    result.followed_coverage = await other.evaluate(() => window.__proxybuild.coverage());
    await page.screenshot({ path: join(out, 'vscode-followed.png') });
  }
  step('done');
} catch (e) {
  result.error = String(e);
  if (page) await page.screenshot({ path: join(out, 'vscode-error.png') }).catch(() => {});
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
