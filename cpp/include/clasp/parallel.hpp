// Work spread over threads: the one pool the batch IK and the dexterity sampling share.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace clasp {

// Calls item(i) for every i in [0, n), in chunks of `chunk` taken in turn by `threads`
// threads (0: all hardware threads), the calling thread among them. Each thread first calls
// make_item() once: the function it returns holds that thread's own workspace.
template <class MakeItem>
void parallel_for(std::size_t n, int threads, std::size_t chunk, MakeItem make_item) {
  std::atomic<std::size_t> next{0};
  auto work = [&]() {
    auto item = make_item();
    for (std::size_t begin; (begin = next.fetch_add(chunk)) < n;) {
      const std::size_t end = std::min(begin + chunk, n);
      for (std::size_t i = begin; i < end; ++i) item(i);
    }
  };
  const int n_threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int t = 1; t < n_threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

}  // namespace clasp
