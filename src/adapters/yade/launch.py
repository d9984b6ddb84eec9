# crossdem's launcher for YADE (src/adapters/yade/launch.py), written beside every script the
# harness runs: `python launch.py SCRIPT ARGS...` runs SCRIPT as `python SCRIPT ARGS...` would
# (same argv, same __main__ namespace, same exit status and traceback), then removes the
# directory that importing yade made. libyade makes it from a fixed template, /tmp/yade-XXXXXX,
# whatever TMPDIR says, and removes it only in O.exitNoBacktrace(); without this every run left
# one behind. The script itself is not touched, so its hash, and the references made from it,
# stay as they are.
#
# The script runs in this module's namespace, which is __main__'s, and not through runpy: yade
# stores its labelled engines as attributes of __main__'s __builtins__, which is the builtins
# module only in __main__ itself (runpy's namespace gets the builtins dict, and yade's import
# fails). The launcher's own names start with _crossdem so that no script meets them.
import os as _crossdem_os
import sys as _crossdem_sys

_crossdem_sys.argv = _crossdem_sys.argv[1:]
__file__ = _crossdem_sys.argv[0]
# A run stopped by a signal or its timeout never reaches the `finally` below. So, when the
# harness names a file in CROSSDEM_YADE_OUTSIDE, yade is imported before the script (the
# script's own import is then a no-op) and the directory is written there, whole, for the
# harness to remove after the kill. Scripts that do not import yade themselves are not run
# this way. The name is written as soon as it can be had: libyade makes the directory in
# yade's boot.initialize(), and yade.wrapper's Omega can name it from the moment the package
# goes on to import yade.system (an audit hook sees that import start), about half-way
# through the import; if that moment never comes, once the import is done.
_crossdem_note = _crossdem_os.environ.get("CROSSDEM_YADE_OUTSIDE")
_crossdem_noted = []


def _crossdem_write_note(omega):
    if _crossdem_noted:
        return
    name = _crossdem_os.path.dirname(omega().tmpFilename())
    with open(_crossdem_note + ".part", "w") as f:
        f.write(name + "\n")
    _crossdem_os.replace(_crossdem_note + ".part", _crossdem_note)
    _crossdem_noted.append(True)
    _crossdem_unpend()


def _crossdem_unpend():
    try:
        _crossdem_os.remove(_crossdem_note + ".pending")
    except OSError:
        pass


def _crossdem_audit(event, args):
    # Called for every audited event of the process, for good: it must be cheap and must
    # never raise into the operation it audits.
    if _crossdem_noted or event != "import" or args[0] != "yade.system":
        return
    try:
        _crossdem_write_note(_crossdem_sys.modules["yade.wrapper"].Omega)
    except Exception:
        pass  # named after the import instead


if _crossdem_note:
    # Between libyade making the directory and the name being written, a kill would leave
    # it with nobody knowing its name. So the pending file says "naming in progress" from
    # before the import until the name is written (or cannot be), and a harness stopping the
    # run lets it get that far first (src/lifecycle.rs, `kill_tree`).
    try:
        open(_crossdem_note + ".pending", "w").close()
    except OSError:
        pass  # as below: only the cleanup after a kill is at stake
    try:
        _crossdem_sys.addaudithook(_crossdem_audit)
        import yade as _crossdem_yade

        try:
            _crossdem_write_note(lambda: _crossdem_yade.O)
        except Exception:
            pass  # the run goes on without its cleanup after a kill, never fails for it
    finally:
        _crossdem_unpend()
try:
    with open(__file__, "rb") as _crossdem_file:
        _crossdem_code = compile(_crossdem_file.read(), __file__, "exec")
    exec(_crossdem_code)
finally:
    _crossdem_yade = _crossdem_sys.modules.get("yade")
    if _crossdem_yade is not None:
        try:
            # rmdir, not rmtree: a script that saved into it keeps what it saved.
            _crossdem_os.rmdir(_crossdem_os.path.dirname(_crossdem_yade.O.tmpFilename()))
        except Exception:
            pass  # the cleanup never replaces the script's own error or exit status
