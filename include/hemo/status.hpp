#pragma once
/// Error values for bad files and settings (STYLE: misuse asserts, bad input returns a message,
/// overload at run time sets a flag in the step result; no exceptions on the hot path).
#include <string>
#include <utility>

namespace hemo {

class Status {
 public:
  Status() = default;
  static Status error(std::string message) {
    Status s;
    s.message_ = std::move(message);
    s.ok_ = false;
    return s;
  }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const std::string& message() const { return message_; }

 private:
  bool ok_ = true;
  std::string message_;
};

}  // namespace hemo
