-- The documented Neovim setup's :ProxybuildPreview, as a user would run it: open a recipe, run
-- the command, print the URL the plugin opens (the `open` option stands in for the browser),
-- then keep Neovim (and the preview server it started) running until the file DONE appears.
--   nvim --headless -u NONE -i NONE -n -c "luafile tests/nvim/preview.lua" -- FILE PLUGIN_DIR SERVER DONE
local function main()
  local args = vim.fn.argv()
  package.path = args[2] .. '/?.lua;' .. package.path
  local opened = nil
  require('proxybuild').setup({ cmd = { args[3], 'lsp' }, open = function(url) opened = url end })
  vim.cmd('edit ' .. vim.fn.fnameescape(args[1]))
  vim.cmd('ProxybuildPreview')
  if not vim.wait(60000, function() return opened ~= nil end, 20) then
    return false
  end
  io.stdout:write('opened ' .. opened .. '\n')
  io.stdout:flush()
  vim.wait(120000, function() return vim.fn.filereadable(args[4]) == 1 end, 50)
  return true
end
local ok, res = pcall(main)
if not ok then io.stderr:write('error: ' .. tostring(res) .. '\n') end
vim.cmd((ok and res) and 'qa!' or 'cq!')
