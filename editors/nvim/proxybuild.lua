-- proxybuild for Neovim (0.7 or newer): `.proxy` files get the `proxy` filetype and are attached
-- to `proxybuild lsp`. Put this file on your 'runtimepath' under lua/ (or add its folder to
-- package.path) and call, in init.lua:
--
--   require('proxybuild').setup({
--     cmd = { 'proxybuild', 'lsp' },               -- the default
--     settings = { buildOnChange = false },        -- the server settings (see the README)
--     preview = '127.0.0.1:0',                     -- where :ProxybuildPreview serves (0: any port)
--     open = nil,                                  -- function(url) to open it (default: vim.ui.open or xdg-open)
--   })
--
-- :ProxybuildPreview starts `proxybuild watch --serve` for the current recipe (once per recipe;
-- it stops with Neovim) and opens its live 3D preview in the browser.
local M = {}

local function root_of(file)
  local dir = vim.fn.fnamemodify(file, ':p:h')
  local git = vim.fn.finddir('.git', dir .. ';')
  if git ~= '' then
    return vim.fn.fnamemodify(git, ':p:h:h')
  end
  return dir
end

local previews = {} -- recipe file -> { job, url }

local function open_url(opts, url)
  if opts.open then
    opts.open(url)
  elseif vim.ui and vim.ui.open then
    vim.ui.open(url)
  else
    vim.fn.jobstart({ vim.fn.has('mac') == 1 and 'open' or 'xdg-open', url }, { detach = true })
  end
end

-- Serve the live preview of the current buffer's recipe and open it.
function M.preview(opts)
  local file = vim.api.nvim_buf_get_name(0)
  if file == '' then
    vim.notify('proxybuild: save the recipe first', vim.log.levels.WARN)
    return
  end
  local p = previews[file]
  if p and p.url then
    open_url(opts, p.url)
    return
  end
  if p then
    return -- starting
  end
  local bin = (opts.cmd or { 'proxybuild' })[1]
  p = { partial = '' }
  previews[file] = p
  p.job = vim.fn.jobstart({ bin, 'watch', '--serve', opts.preview or '127.0.0.1:0', file }, {
    -- A callback's first item continues the last one's unfinished line; its last item is the
    -- start of the next line ('' after a newline).
    on_stderr = function(_, lines)
      lines[1] = p.partial .. lines[1]
      p.partial = table.remove(lines)
      for _, l in ipairs(lines) do
        local url = l:match('^preview: (http://%S+)')
        if url and not p.url then
          p.url = url
          vim.schedule(function() open_url(opts, url) end)
        end
      end
    end,
    on_exit = function(_, code)
      previews[file] = nil
      if not p.url then
        vim.schedule(function()
          vim.notify('proxybuild: the preview did not start (exit ' .. code .. ')', vim.log.levels.ERROR)
        end)
      end
    end,
  })
  if p.job <= 0 then
    previews[file] = nil
    vim.notify('proxybuild: cannot run ' .. bin, vim.log.levels.ERROR)
  end
end

function M.setup(opts)
  opts = opts or {}
  local cmd = opts.cmd or { 'proxybuild', 'lsp' }
  vim.api.nvim_create_user_command('ProxybuildPreview', function() M.preview(opts) end,
    { desc = 'proxybuild: serve the live 3D preview of this recipe and open it' })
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
