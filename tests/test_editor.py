"""The editor's view: the real yaml-language-server (VS Code, Neovim, Helix, ...) reads the
shipped schema through a scene's header line, says nothing about the shipped scenes, shows a
key's description on hover and underlines mistakes on their lines.

Needs the server (``npm install -g yaml-language-server``, or its path in
ECS_ANIM_YAML_LANGUAGE_SERVER); skipped without it.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

from conftest import ROOT, SCENES

_LOCAL = Path(__file__).resolve().parent.parent / ".ci" / "node" / "node_modules" / ".bin" / "yaml-language-server"
SERVER = (os.environ.get("ECS_ANIM_YAML_LANGUAGE_SERVER") or shutil.which("yaml-language-server")
          or (str(_LOCAL) if _LOCAL.exists() else None))  # .ci/run installs it there
pytestmark = pytest.mark.skipif(SERVER is None, reason="yaml-language-server is not installed "
                                "(npm install -g yaml-language-server, or set ECS_ANIM_YAML_LANGUAGE_SERVER)")


class LanguageServer:
    """A minimal LSP client over stdio: enough to open documents and ask for diagnostics and hovers."""

    def __init__(self, command: str):
        self.process = subprocess.Popen([command, "--stdio"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL)
        self.messages: queue.Queue = queue.Queue()
        self.ids = iter(range(1, 1_000_000))
        threading.Thread(target=self._read, daemon=True).start()
        self.request("initialize", {"processId": None, "rootUri": ROOT.as_uri(), "capabilities": {}})
        self.notify("initialized", {})
        self.notify("workspace/didChangeConfiguration",
                    {"settings": {"yaml": {"validate": True, "hover": True, "schemaStore": {"enable": False}}}})

    def _read(self) -> None:
        stream = self.process.stdout
        while True:
            length = None
            while (line := stream.readline().decode()) not in ("\r\n", ""):
                name, _, value = line.partition(":")
                if name.lower() == "content-length":
                    length = int(value)
            if length is None:
                return
            self.messages.put(json.loads(stream.read(length)))

    def _send(self, message: dict) -> None:
        data = json.dumps({"jsonrpc": "2.0", **message}).encode()
        self.process.stdin.write(b"Content-Length: %d\r\n\r\n" % len(data) + data)
        self.process.stdin.flush()

    def notify(self, method: str, params: dict) -> None:
        self._send({"method": method, "params": params})

    def request(self, method: str, params: dict):
        ident = next(self.ids)
        self._send({"id": ident, "method": method, "params": params})
        return self._wait(lambda m: m.get("id") == ident and "method" not in m)["result"]

    def _wait(self, wanted, timeout: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                message = self.messages.get(timeout=0.5)
            except queue.Empty:
                continue
            if "method" in message and "id" in message:  # the server asks (configuration): answer
                self._send({"id": message["id"], "result": [{"validate": True}] if message["method"] == "workspace/configuration" else None})
            elif wanted(message):
                return message
        raise TimeoutError("yaml-language-server did not answer in time")

    def diagnostics(self, path, text: str) -> list[dict]:
        """Open ``text`` as the document ``path`` and return the server's diagnostics for it."""
        uri = path.resolve().as_uri()
        self.notify("textDocument/didOpen", {"textDocument": {"uri": uri, "languageId": "yaml", "version": 1, "text": text}})
        found = self._wait(lambda m: m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] == uri)
        return found["params"]["diagnostics"]

    def hover(self, path, line: int, character: int) -> str:
        result = self.request("textDocument/hover", {"textDocument": {"uri": path.resolve().as_uri()},
                                                     "position": {"line": line, "character": character}})
        contents = (result or {}).get("contents", "")
        return contents.get("value", "") if isinstance(contents, dict) else str(contents)

    def close(self) -> None:
        self.process.kill()
        self.process.wait()


@pytest.fixture(scope="module")
def server():
    client = LanguageServer(SERVER)
    yield client
    client.close()


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_the_editor_finds_nothing_wrong_in_a_shipped_scene(server, path):
    assert server.diagnostics(path, path.read_text()) == []


def test_the_editor_shows_a_description_on_hover(server):
    path = ROOT / "scenes" / "fountain.yaml"
    lines = path.read_text().split("\n")
    row = next(i for i, line in enumerate(lines) if line.strip().startswith("count:"))
    server.diagnostics(path, path.read_text())
    text = server.hover(path, row, lines[row].index("count") + 1)
    assert "particles in the pool" in text, f"hover should show the schema's description, got {text!r}"


def test_the_editor_underlines_mistakes_on_their_lines(server):
    """A scene beside the shipped ones (its header's relative path must resolve)."""
    path = ROOT / "scenes" / "_editor_test.yaml"  # opened in the server only, never written
    text = ("# yaml-language-server: $schema=../schema/scene.schema.json\n"
            "entities:\n"
            "  - name: e\n"
            "    emitter: {count: 0, integratr: rk4}\n"
            "    transform: {translation: [0, 1]}\n"
            "    materal: {}\n")
    found = {(d["range"]["start"]["line"], d["message"]) for d in server.diagnostics(path, text)}
    lines = {line for line, _ in found}
    assert lines == {3, 4, 5}, f"expected problems on lines 4, 5 and 6 (0-based 3, 4, 5), got {sorted(found)}"
    assert any("integratr" in message for _, message in found)
    assert any("materal" in message for _, message in found)
