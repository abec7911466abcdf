-- A real client: Neovim (0.7 or newer) opens a recipe, attaches `proxybuild lsp`, waits for the
-- first diagnostics, prints them one per line and exits 0 (non-zero when none arrived).
--   nvim --headless -u NONE -i NONE -n -c "luafile tests/nvim/lsp_diag.lua" -- FILE SERVER [ARGS...]
-- Output: FILE:LINE:COL: SEVERITY CODE: MESSAGE (1-based line and column).
local function main()
  local args = vim.fn.argv()
  local file = vim.fn.fnamemodify(args[1], ':p')
  local got = nil
  local client = vim.lsp.start_client({
    name = 'proxybuild',
    cmd = { unpack(args, 2) },
    root_dir = vim.fn.fnamemodify(file, ':h'),
    handlers = {
      ['textDocument/publishDiagnostics'] = function(err, result, ctx, config)
        got = result
        vim.lsp.diagnostic.on_publish_diagnostics(err, result, ctx, config)
      end,
    },
  })
  assert(client, 'the server did not start')
  vim.cmd('edit ' .. vim.fn.fnameescape(file))
  local buf = vim.api.nvim_get_current_buf()
  vim.lsp.buf_attach_client(buf, client)
  local ok = vim.wait(30000, function() return got ~= nil end, 20)
  if ok then
    for _, d in ipairs(vim.diagnostic.get(buf)) do
      io.stdout:write(('%s:%d:%d: %s %s: %s\n'):format(args[1], d.lnum + 1, d.col + 1,
        vim.diagnostic.severity[d.severity], tostring(d.code), d.message))
    end
  end
  vim.lsp.stop_client(client)
  vim.wait(3000, function() return vim.lsp.get_client_by_id(client) == nil end, 20)
  return ok
end
local ok, res = pcall(main)
if not ok then io.stderr:write('error: ' .. tostring(res) .. '\n') end
vim.cmd((ok and res) and 'qa!' or 'cq!')
