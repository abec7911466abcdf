-- The documented Neovim setup (editors/nvim/proxybuild.lua), used as a user would: open a
-- recipe, wait for its diagnostics, print them (FILE:LINE:COL: CODE), exit 0 (non-zero when none).
--   nvim --headless -u NONE -i NONE -n -c "luafile tests/nvim/plugin_diag.lua" -- FILE PLUGIN_DIR SERVER
local function main()
  local args = vim.fn.argv()
  package.path = args[2] .. '/?.lua;' .. package.path
  require('proxybuild').setup({ cmd = { args[3], 'lsp' } })
  vim.cmd('edit ' .. vim.fn.fnameescape(args[1]))
  local ok = vim.wait(30000, function() return #vim.diagnostic.get(0) > 0 end, 20)
  for _, d in ipairs(vim.diagnostic.get(0)) do
    io.stdout:write(('%s:%d:%d: %s\n'):format(args[1], d.lnum + 1, d.col + 1, tostring(d.code)))
  end
  return ok and vim.bo.filetype == 'proxy'
end
local ok, res = pcall(main)
if not ok then io.stderr:write('error: ' .. tostring(res) .. '\n') end
vim.cmd((ok and res) and 'qa!' or 'cq!')
