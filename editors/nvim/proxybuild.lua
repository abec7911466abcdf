-- proxybuild for Neovim (0.7 or newer): `.proxy` files get the `proxy` filetype and are attached
-- to `proxybuild lsp`. Put this file on your 'runtimepath' under lua/ (or add its folder to
-- package.path) and call, in init.lua:
--
--   require('proxybuild').setup({
--     cmd = { 'proxybuild', 'lsp' },               -- the default
--     settings = { buildOnChange = false },        -- the server settings (see the README)
--   })
local M = {}

local function root_of(file)
  local dir = vim.fn.fnamemodify(file, ':p:h')
  local git = vim.fn.finddir('.git', dir .. ';')
  if git ~= '' then
    return vim.fn.fnamemodify(git, ':p:h:h')
  end
  return dir
end

function M.setup(opts)
  opts = opts or {}
  local cmd = opts.cmd or { 'proxybuild', 'lsp' }
  vim.cmd('autocmd BufRead,BufNewFile *.proxy setfiletype proxy')
  local clients = {} -- one server per root folder
  vim.api.nvim_create_autocmd('FileType', {
    pattern = 'proxy',
    callback = function(args)
      local root = root_of(vim.api.nvim_buf_get_name(args.buf))
      local id = clients[root]
      if id == nil or vim.lsp.get_client_by_id(id) == nil then
        id = vim.lsp.start_client({ name = 'proxybuild', cmd = cmd, root_dir = root, init_options = opts.settings or {} })
        clients[root] = id
      end
      if id then
        vim.lsp.buf_attach_client(args.buf, id)
      end
    end,
  })
end

return M
