#include "bench/peers/ort_peer.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

extern char** environ;

namespace kestrel::peers {
namespace {

std::string WriteRaw(const std::string& path, const std::vector<float>& values) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(values.data()), std::streamsize(values.size() * sizeof(float)));
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  return path;
}

std::vector<float> ReadRawFloats(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  std::vector<float> values(size_t(in.tellg()) / sizeof(float));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(values.data()), std::streamsize(values.size() * sizeof(float)));
  return values;
}

}  // namespace

NodeProcess::NodeProcess(const std::string& node, const std::string& script) {
  int to_child[2], from_child[2];
  if (pipe(to_child) != 0 || pipe(from_child) != 0) throw std::runtime_error("pipe: " + std::string(strerror(errno)));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, to_child[0], STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&actions, from_child[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, to_child[1]);
  posix_spawn_file_actions_addclose(&actions, from_child[0]);
  std::string node_arg = node, script_arg = script;
  char* argv[] = {node_arg.data(), script_arg.data(), nullptr};
  const int error = posix_spawnp(&pid_, node.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  close(to_child[0]);
  close(from_child[1]);
  if (error != 0) throw std::runtime_error("cannot start '" + node + " " + script + "': " + strerror(error));
  to_ = fdopen(to_child[1], "w");
  from_ = fdopen(from_child[0], "r");
}

NodeProcess::~NodeProcess() {
  if (to_ != nullptr) {
    std::fputs("{\"cmd\":\"quit\"}\n", to_);
    std::fclose(to_);
  }
  if (from_ != nullptr) std::fclose(from_);
  if (pid_ > 0) waitpid(pid_, nullptr, 0);
}

nlohmann::json NodeProcess::Request(const nlohmann::json& request) {
  const std::string line = request.dump() + "\n";
  if (std::fputs(line.c_str(), to_) < 0 || std::fflush(to_) != 0) {
    throw std::runtime_error("ONNX Runtime server: cannot send a request (did it exit?)");
  }
  std::string reply;
  char buffer[65536];
  while (std::fgets(buffer, sizeof buffer, from_) != nullptr) {
    reply += buffer;
    if (!reply.empty() && reply.back() == '\n') break;
  }
  if (reply.empty()) throw std::runtime_error("ONNX Runtime server: no reply to " + request.value("cmd", "?"));
  nlohmann::json parsed = nlohmann::json::parse(reply);
  if (!parsed.value("ok", false)) {
    throw std::runtime_error("ONNX Runtime server: " + request.value("cmd", std::string("?")) + ": " +
                             parsed.value("error", std::string("unknown error")));
  }
  return parsed;
}

OrtPeer::OrtPeer(NodeProcess& node, const std::string& id, const std::string& label, const std::string& onnx_path,
                 int threads, const PeerInput& input, const std::string& work_dir, const std::string& optimized_path)
    : node_(node), id_(id), label_(label), work_dir_(work_dir) {
  nlohmann::json load = {{"cmd", "load"}, {"id", id}, {"path", onnx_path}, {"threads", threads}};
  if (!optimized_path.empty()) load["optimized_path"] = optimized_path;
  const nlohmann::json loaded = node_.Request(load);
  details_ = "onnxruntime-node " + loaded.value("version", std::string("?")) + ", " +
             std::filesystem::path(onnx_path).filename().string() + ", " + std::to_string(threads) +
             " intra-op thread(s)";
  SetInput(input);
}

void OrtPeer::SetInput(const PeerInput& input) {
  nlohmann::json inputs = nlohmann::json::object();
  const std::string image = WriteRaw(work_dir_ + "/" + id_ + "_input.f32", input.image.values);
  inputs["input"] = {{"file", image}, {"dims", input.image.dims}, {"type", "float32"}};
  int k = 0;
  for (const auto& [name, tensor] : input.state) {
    const std::string file = WriteRaw(work_dir_ + "/" + id_ + "_state_" + std::to_string(k++) + ".f32", tensor.values);
    inputs[name] = {{"file", file}, {"dims", tensor.dims}, {"type", "float32"}};
  }
  node_.Request({{"cmd", "inputs"}, {"id", id_}, {"inputs", inputs}});
}

std::vector<double> OrtPeer::Time(int frames) {
  return node_.Request({{"cmd", "time"}, {"id", id_}, {"frames", frames}})["ms"].get<std::vector<double>>();
}

Tensors OrtPeer::Outputs() {
  const std::string dir = work_dir_ + "/" + id_ + "_outputs";
  std::filesystem::create_directories(dir);
  const nlohmann::json reply = node_.Request({{"cmd", "outputs"}, {"id", id_}, {"dir", dir}});
  Tensors tensors;
  for (const auto& [name, spec] : reply["outputs"].items()) {
    if (spec["type"] != "float32") continue;
    tensors[name] = {spec["dims"].get<std::vector<int64_t>>(), ReadRawFloats(spec["file"])};
  }
  return tensors;
}

}  // namespace kestrel::peers
