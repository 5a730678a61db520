#pragma once
// A module's log lines while a test runs (e.g. log::get("publish")): another thread may write
// them while the test reads, both under the sink's mutex. Construct it before the code under test
// starts logging, and let it outlive that code's threads.

#include <algorithm>
#include <memory>
#include <mutex>
#include <string>

#include <spdlog/sinks/base_sink.h>

#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::test {

class LogCapture {
 public:
  explicit LogCapture(std::string module)
      : module_(std::move(module)), sink_(std::make_shared<Sink>()) {
    log::get(module_)->sinks().push_back(sink_);
  }
  ~LogCapture() {
    auto& sinks = log::get(module_)->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }
  LogCapture(const LogCapture&) = delete;
  LogCapture& operator=(const LogCapture&) = delete;

  // How many times `text` occurs in the lines logged so far.
  int count(const std::string& text) {
    const std::string all = sink_->text();
    int n = 0;
    for (size_t at = all.find(text); at != std::string::npos; at = all.find(text, at + 1))
      ++n;
    return n;
  }

 private:
  class Sink final : public spdlog::sinks::base_sink<std::mutex> {
   public:
    std::string text() {
      std::lock_guard<std::mutex> lock(mutex_);
      return text_;
    }

   protected:
    void sink_it_(const spdlog::details::log_msg& msg) override {
      text_.append(msg.payload.data(), msg.payload.size());
      text_ += '\n';
    }
    void flush_() override {}

   private:
    std::string text_;
  };
  std::string module_;
  std::shared_ptr<Sink> sink_;
};

}  // namespace ego3dpose::test
